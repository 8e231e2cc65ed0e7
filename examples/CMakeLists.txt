# Examples build against the installed-style targets, as a user's project would.

# A C client of libgetabspos.so: dlopen + dlsym through CncGetAbsolutePositionType.
add_executable(getabspos_client getabspos_client.c)
target_include_directories(getabspos_client PRIVATE ${PROJECT_SOURCE_DIR}/master/include)
target_link_libraries(getabspos_client PRIVATE ${CMAKE_DL_LIBS})
add_dependencies(getabspos_client getabspos)
set_target_properties(getabspos_client PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON)
if(CMAKE_C_COMPILER_ID MATCHES "GNU|Clang")
  target_compile_options(getabspos_client PRIVATE -Wall -Wextra -Wpedantic)
endif()
# Installed as a helper of the installed demo (libexec: not a user command).
if(DS402_INSTALL)
  install(TARGETS getabspos_client RUNTIME DESTINATION ${CMAKE_INSTALL_LIBEXECDIR}/ds402)
endif()
