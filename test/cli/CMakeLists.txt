# The command-line conventions every program shares (cli/conventions.hpp) and
# the generated completion and man page (cli/reference.hpp).
ds402_test(NAME test_cli LABEL cli
  SOURCES test_conventions.cpp
  LIBRARIES ds402_cli)
