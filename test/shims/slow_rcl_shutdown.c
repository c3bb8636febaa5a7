/* LD_PRELOAD shim: rcl_shutdown() sleeps SLOW_RCL_SHUTDOWN_MS first, widening the window between
   rclpy's deferred signal thread triggering the sigint guard conditions and shutting the context down. */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <stdlib.h>
#include <unistd.h>
typedef int (*fn_t)(void *);
int rcl_shutdown(void *context) {
  static fn_t real;
  if (!real) real = (fn_t)dlsym(RTLD_NEXT, "rcl_shutdown");
  if (!real) { void *h = dlopen("librcl.so", RTLD_LAZY | RTLD_NOLOAD); if (h) real = (fn_t)dlsym(h, "rcl_shutdown"); }
  if (!real) abort();
  const char *ms = getenv("SLOW_RCL_SHUTDOWN_MS");
  usleep((ms ? atoi(ms) : 200) * 1000);
  return real(context);
}
