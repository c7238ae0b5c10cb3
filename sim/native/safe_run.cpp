// JSBSim's FGFDMExec::Run() with its C++ exceptions caught (sim/jsbsim_native.py).
//
// The compiled truth loop calls Run() from numba code, which has no C++ exception handling: an
// exception thrown inside Run() (a property missing from a function, found only when that branch is
// first evaluated) would unwind into numba's frames and terminate the process, so a campaign could
// not turn it into a failed row. numba calls tellsim_safe_run instead; it calls the real Run(), and
// on an exception keeps its message, tells the caller "JSBSim stopped" (false), and the Python side
// raises a TellsimError with the message (tellsim_last_error).
//
// Built at first use with the machine's C++ compiler (c++ -O2 -shared -fPIC); without one the flights
// step JSBSim from Python, where jsbsim's Cython wrapper turns exceptions into Python ones.
#include <cstring>
#include <exception>

typedef bool (*run_function)(void *);

static run_function real_run = nullptr;
static char last_error[512];

extern "C" void tellsim_set_run(void *address) { real_run = reinterpret_cast<run_function>(address); }

extern "C" bool tellsim_safe_run(void *fdm) {
    try {
        return real_run(fdm);
    } catch (const std::exception &error) {
        std::strncpy(last_error, error.what(), sizeof(last_error) - 1);
    } catch (...) {
        std::strncpy(last_error, "a C++ exception that is not a std::exception", sizeof(last_error) - 1);
    }
    return false;
}

extern "C" const char *tellsim_last_error(void) { return last_error; }

extern "C" void tellsim_clear_error(void) { last_error[0] = '\0'; }
