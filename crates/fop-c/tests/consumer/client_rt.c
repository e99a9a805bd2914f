/* client_rt: the fopd client's realtime contract, counted from C against a running fopd
 * through the installed libfop. This program interposes malloc, calloc, realloc,
 * posix_memalign, aligned_alloc, memalign and the pthread mutex, rwlock and spin lock
 * functions and counts the calls the measuring thread makes between registration and the
 * end of its loop; any call fails the test.
 *
 *   client_rt SERVICE spin|event [CYCLES]
 */
#define _GNU_SOURCE
#include <dlfcn.h>
#include <errno.h>
#include <math.h>
#include <pthread.h>
#include <stdbool.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include <fop.h>

extern void *__libc_malloc(size_t);
extern void *__libc_calloc(size_t, size_t);
extern void *__libc_realloc(void *, size_t);
extern void *__libc_memalign(size_t, size_t);

static __thread int counting;
static __thread unsigned long allocs, locks;

void *malloc(size_t n) {
  if (counting) ++allocs;
  return __libc_malloc(n);
}
void *calloc(size_t a, size_t b) {
  if (counting) ++allocs;
  return __libc_calloc(a, b);
}
void *realloc(void *p, size_t n) {
  if (counting) ++allocs;
  return __libc_realloc(p, n);
}
int posix_memalign(void **out, size_t align, size_t n) {
  if (counting) ++allocs;
  void *p = __libc_memalign(align, n);
  if (!p) return ENOMEM;
  *out = p;
  return 0;
}
void *aligned_alloc(size_t align, size_t n) {
  if (counting) ++allocs;
  return __libc_memalign(align, n);
}
void *memalign(size_t align, size_t n) {
  if (counting) ++allocs;
  return __libc_memalign(align, n);
}

typedef int (*lock_fn)(void *);
static lock_fn real_mutex_lock, real_mutex_trylock, real_rw_rd, real_rw_wr, real_spin;

#define LOCK_WRAPPER(name, real, type)  \
  int name(type *m) {                   \
    if (counting) ++locks;              \
    return real((void *)m);             \
  }
LOCK_WRAPPER(pthread_mutex_lock, real_mutex_lock, pthread_mutex_t)
LOCK_WRAPPER(pthread_mutex_trylock, real_mutex_trylock, pthread_mutex_t)
LOCK_WRAPPER(pthread_rwlock_rdlock, real_rw_rd, pthread_rwlock_t)
LOCK_WRAPPER(pthread_rwlock_wrlock, real_rw_wr, pthread_rwlock_t)
LOCK_WRAPPER(pthread_spin_lock, real_spin, pthread_spinlock_t)

__attribute__((constructor)) static void resolve(void) {
  real_mutex_lock = (lock_fn)dlsym(RTLD_NEXT, "pthread_mutex_lock");
  real_mutex_trylock = (lock_fn)dlsym(RTLD_NEXT, "pthread_mutex_trylock");
  real_rw_rd = (lock_fn)dlsym(RTLD_NEXT, "pthread_rwlock_rdlock");
  real_rw_wr = (lock_fn)dlsym(RTLD_NEXT, "pthread_rwlock_wrlock");
  real_spin = (lock_fn)dlsym(RTLD_NEXT, "pthread_spin_lock");
  if (!real_mutex_lock || !real_mutex_trylock || !real_rw_rd || !real_rw_wr || !real_spin) {
    fprintf(stderr, "client_rt: cannot resolve the pthread functions\n");
    abort();
  }
}

static int fail(const char *what, FopCode code) {
  counting = 0;
  fprintf(stderr, "client_rt: %s: %s (%s)\n", what, fop_last_error_message(),
          fop_code_name(code));
  return 1;
}

int main(int argc, char **argv) {
  if (argc < 3) {
    fprintf(stderr, "usage: %s SERVICE spin|event [CYCLES]\n", argv[0]);
    return 2;
  }
  long cycles = argc > 3 ? atol(argv[3]) : 2000;
  FopClientOptions o = fop_client_options_default();
  o.service = argv[1];
  o.wait = strcmp(argv[2], "spin") == 0 ? FOP_WAIT_SPIN : FOP_WAIT_EVENT;
  o.timeout_us = 500000;
  FopClient *c = NULL;
  FopProblem *p = NULL;
  FopCode code;
  if ((code = fop_client_connect(&o, &c)) != FOP_OK) return fail("connect", code);
  if ((code = fop_demo_problem(&p)) != FOP_OK) return fail("demo problem", code);
  static FopResponse r; /* 1.7 kB: static, not on a small realtime stack */
  if ((code = fop_client_register(c, p, NULL, NULL, &r)) != FOP_OK) return fail("register", code);

  /* The measured loop: everything it needs is on the stack or static. */
  double w[6], pose[7], bad[6] = {0, NAN, 0, 0, 0, 0};
  long answers = 0, optimal = 0;
  counting = 1;
  for (long k = 0; k < cycles; ++k) {
    double t = (double)k * 1e-3;
    fop_demo_wrench_at(t, w);
    fop_demo_pose_at(t, pose);
    if (k % 2 == 0) {
      if ((code = fop_client_send_at(c, w, pose)) != FOP_OK) return fail("send_at", code);
      if (fop_client_send(c, w) != FOP_ERROR_STATE) return fail("second send", FOP_OK);
      bool answered = false;
      while (!answered)
        if ((code = fop_client_poll(c, &r, &answered)) != FOP_OK) return fail("poll", code);
    } else {
      if ((code = fop_client_solve(c, w, &r)) != FOP_OK) return fail("solve", code);
    }
    ++answers;
    if (r.status == FOP_STATUS_OPTIMAL) ++optimal;
  }
  bool answered;
  if (fop_client_send(c, bad) != FOP_ERROR_INVALID) return fail("bad wrench accepted", FOP_OK);
  if (fop_client_poll(c, &r, &answered) != FOP_ERROR_STATE) return fail("poll", FOP_OK);
  counting = 0;

  printf("client_rt (%s): %ld answers (%ld optimal), last F_max %.3f N; after register: %lu "
         "allocations, %lu pthread lock calls\n",
         argv[2], answers, optimal, r.f_max, allocs, locks);
  fop_client_unregister(c);
  fop_client_free(c);
  fop_problem_free(p);
  return (allocs == 0 && locks == 0 && optimal == answers) ? 0 : 1;
}
