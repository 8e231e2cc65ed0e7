# The protocol core links no I/O (DESIGN principle "protocol logic without
# I/O", held at link time): none of the object files of LIBRARY needs a
# symbol that opens a socket or a file, reads or writes a descriptor, waits,
# reads a clock or starts a thread. nm lists what each object file leaves
# undefined; any of those is a failure that names the object and the symbol.
#
# As a check of the check, CONTROL (canopen_io, which does all of that) must
# show the same scan finding `socket` and `clock_gettime`: a scan that finds
# nothing anywhere (a wrong nm, an empty archive) fails instead of passing.
#
#   cmake -DNM=<nm> -DLIBRARY=<libcanopen_core.a> -DCONTROL=<libcanopen_io.a> -P check_no_io_symbols.cmake

foreach(var NM LIBRARY CONTROL)
  if(NOT DEFINED ${var})
    message(FATAL_ERROR "check_no_io_symbols: pass -D${var}=...")
  endif()
endforeach()

# C library calls: sockets, descriptors and files, waiting, clocks, threads,
# the environment (the fortified _chk / _2 variants included).
set(c_symbols
  socket socketpair connect bind listen accept accept4 shutdown
  send sendto sendmsg sendmmsg recv recvfrom recvmsg recvmmsg
  read write readv writev pread pread64 pwrite pwrite64 __read_chk __recv_chk __recvfrom_chk
  open open64 openat openat64 __open_2 __open64_2 __openat_2 creat fopen fopen64 fdopen freopen
  close ioctl fcntl fcntl64 dup dup2 pipe pipe2 mkdir unlink rename remove stat stat64 fstat
  lstat __xstat __fxstat
  poll ppoll __poll_chk select pselect epoll_create epoll_create1 epoll_ctl epoll_wait epoll_pwait
  timerfd_create timerfd_settime eventfd
  clock_gettime gettimeofday time nanosleep clock_nanosleep usleep sleep
  pthread_create getenv secure_getenv)
list(JOIN c_symbols "|" c_alternatives)
set(c_pattern "^(${c_alternatives})(@.*)?$")
# C++ library: clocks, file streams, the file system, threads.
set(cxx_pattern
  "std::chrono::_V2::(steady|system|high_resolution)_clock::now|std::basic_(i|o)?fstream|std::basic_filebuf|std::filesystem::|std::thread|std::this_thread")

function(scan archive out_var)
  execute_process(COMMAND "${NM}" -A -u -C "${archive}"
    OUTPUT_VARIABLE listing ERROR_VARIABLE errors RESULT_VARIABLE status)
  if(NOT status EQUAL 0)
    message(FATAL_ERROR "check_no_io_symbols: ${NM} -A -u -C ${archive} failed (${status}): ${errors}")
  endif()
  string(REPLACE "\n" ";" lines "${listing}")
  set(found "")
  foreach(line IN LISTS lines)
    # "libx.a:member.cpp.o:                 U symbol" (a shared library: "libx.so:   U symbol")
    if(NOT line MATCHES "^(.*):[ \t]+U (.+)$")
      continue()
    endif()
    set(member "${CMAKE_MATCH_1}")
    set(symbol "${CMAKE_MATCH_2}")
    if(symbol MATCHES "${c_pattern}" OR symbol MATCHES "${cxx_pattern}")
      list(APPEND found "${member}: ${symbol}")
    endif()
  endforeach()
  set(${out_var} "${found}" PARENT_SCOPE)
endfunction()

scan("${CONTROL}" control_found)
foreach(expected socket clock_gettime)
  set(hits "${control_found}")
  list(FILTER hits INCLUDE REGEX ": ${expected}$")
  if(hits STREQUAL "")
    message(FATAL_ERROR "check_no_io_symbols: the scan finds no '${expected}' in ${CONTROL}, "
                        "which calls it: the check itself is broken (nm output format?)")
  endif()
endforeach()

scan("${LIBRARY}" found)
if(NOT found STREQUAL "")
  list(REMOVE_DUPLICATES found)
  list(JOIN found "\n  " text)
  message(FATAL_ERROR "${LIBRARY} needs I/O, clock or thread symbols; the protocol core must not "
                      "(move that code to canopen_io, or inject what it needs):\n  ${text}")
endif()
message(STATUS "${LIBRARY}: no socket, file, clock or thread symbol needed "
               "(the control ${CONTROL} needs them, as it should)")
