/*
 * GetAbsolutePosition: the axis positions of the homed robot, for a CNC
 * controller that loads this library at run time (the paper's Fig. 8, made
 * correct: it compiles as C and as C++, __stdcall and dllexport/dllimport
 * exist only on Windows, and the function-pointer typedef for dlsym /
 * GetProcAddress is kept).
 *
 * The library finds its drives from the environment, read at the first call:
 *   DS402_BUS      the bus URI (default: the configuration's [bus] uri, else
 *                  vcan0 if that interface is up, else ipc:ds402)
 *   DS402_CONFIG   the robot configuration (default: share/ds402/robot.toml
 *                  of the prefix this library is installed in, found from the
 *                  library's own path; from a build tree the source tree's
 *                  examples/robot.toml)
 *   DS402_IPC_DIR  where ipc:NAME sockets live (default $XDG_RUNTIME_DIR/ds402-ipc,
 *                  else /tmp/ds402-ipc-<uid>)
 * On the first call it starts one background thread that listens to the
 * drives' TPDO1 (statusword, mode) and TPDO2 (statusword, position actual
 * value 0x6064) and answers every call from that image, without an SDO round
 * trip. It is a passive listener: it sends nothing (no NMT, no SDO); a master
 * (ds402-master home-all) must have brought the drives up and homed them.
 *
 * Axes: the [[axis]] named x, y, z, a, b (else the first five in file order)
 * give x, y, z, a, b in degrees at the output shaft, from the homed counts
 * (0 = the home point when 0x607C is 0); c is always 0.
 *
 * Time bound: the first call, and a call that retries a bus that was down (at
 * most once a second; calls in between return GETABSPOS_BUS_DOWN at once),
 * returns at the latest 350 ms after it was made, reading the configuration
 * and opening the bus included: it waits for the first TPDOs of every axis
 * until then. The one thing the bound cannot include is the scheduler: the
 * calling thread runs again when the kernel wakes it after that deadline
 * (microseconds on an idle machine, more on a saturated one). Every other
 * call only takes a mutex and copies six numbers.
 */
#ifndef GETABSPOS_H
#define GETABSPOS_H

#if defined(_WIN32)
#define GETABSPOS_CALL __stdcall
#if defined(GETABSPOSITION_EXPORTS)
#define GETABSPOS_API __declspec(dllexport)
#else
#define GETABSPOS_API __declspec(dllimport)
#endif
#else
#define GETABSPOS_CALL
#define GETABSPOS_API __attribute__((visibility("default")))
#endif

#ifdef __cplusplus
extern "C" {
#endif

/** Return codes of GetAbsolutePosition. */
enum GetAbsPosStatus {
  GETABSPOS_OK = 0,        /**< all five positions are valid */
  GETABSPOS_NOT_HOMED = 1, /**< an axis's TPDO1 does not show homing mode 6 with statusword bit 12
                                (homing attained) set and bit 13 clear; values are unreferenced */
  GETABSPOS_BUS_DOWN = 2,  /**< the bus could not be opened or went away (values 0); an ipc:
                                hub that restarts is reconnected to (50 ms doubling to 2 s) */
  GETABSPOS_NODE_LOST = 3, /**< a drive sent no TPDO for 3 x its 100 ms event timer (or never) */
  GETABSPOS_NOT_CONFIGURED = 4,   /**< the configuration could not be read; see DS402_CONFIG */
  GETABSPOS_INVALID_ARGUMENT = 5, /**< a NULL pointer was passed */
  GETABSPOS_INTERNAL_ERROR = 6    /**< an unexpected error inside the library */
};

/** The type to cast dlsym("GetAbsolutePosition") / GetProcAddress to. */
typedef int(GETABSPOS_CALL* CncGetAbsolutePositionType)(double* x, double* y, double* z, double* a,
                                                        double* b, double* c);

/**
 * Writes the positions of axes 1-5 (x, y, z, a, b) in degrees at the output
 * shaft, from the homed encoder counts, and c = 0 (the robot has five axes).
 * Returns a GetAbsPosStatus; when several apply, the first of NOT_CONFIGURED,
 * BUS_DOWN, NODE_LOST, NOT_HOMED. Thread-safe. Never throws; blocks at most
 * as said above (350 ms after the first call began).
 */
GETABSPOS_API int GETABSPOS_CALL GetAbsolutePosition(double* x, double* y, double* z, double* a,
                                                     double* b, double* c);

#ifdef __cplusplus
}
#endif

#endif /* GETABSPOS_H */
