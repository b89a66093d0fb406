/* A fake OpenHaptics libHD: a scheduler thread that calls the scheduled callbacks every millisecond,
 * a device state the test sets (mm, column-major transform), and a record of the force (N) and torque
 * (mN·m) set, and of calls made outside a frame. */
#include <pthread.h>
#include <string.h>
#include <time.h>

typedef unsigned int HDuint;
typedef unsigned int (*HDSchedulerCallback)(void *);
typedef struct { unsigned int errorCode; int internalErrorCode; unsigned int hHD; } HDErrorInfo;

static pthread_mutex_t lock = PTHREAD_MUTEX_INITIALIZER;
static double transform[16] = {1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1}, vel[3], angvel[3];
static double force[3], torque[3];
static int buttons, in_frame, outside_frame, frames, enabled_force, init_null_name = -1, stopped;
static HDSchedulerCallback cb;
static void *cb_data;
static volatile int running, cb_done;
static pthread_t thread;

unsigned int hdInitDevice(const char *name) { init_null_name = name == 0; return 1; }
void hdDisableDevice(unsigned int h) { (void)h; }
void hdEnable(unsigned int cap) { if (cap == 0x4000) enabled_force = 1; }
HDErrorInfo hdGetError(void) { HDErrorInfo e = {0, 0, 0}; return e; }
const char *hdGetErrorString(unsigned int code) { (void)code; return "fake hd error"; }
unsigned long hdScheduleAsynchronous(HDSchedulerCallback f, void *data, unsigned short prio) {
    (void)prio; cb = f; cb_data = data; cb_done = 0; return 7;
}
void hdUnschedule(unsigned long h) { (void)h; cb = 0; }
void hdBeginFrame(unsigned int h) { (void)h; in_frame = 1; frames++; }
void hdEndFrame(unsigned int h) { (void)h; in_frame = 0; }
void hdGetDoublev(unsigned int p, double *out) {
    if (!in_frame) outside_frame++;
    pthread_mutex_lock(&lock);
    if (p == 0x2052) memcpy(out, transform, sizeof transform);
    else if (p == 0x2051) memcpy(out, vel, sizeof vel);
    else if (p == 0x2053) memcpy(out, angvel, sizeof angvel);
    pthread_mutex_unlock(&lock);
}
void hdGetIntegerv(unsigned int p, int *out) { if (!in_frame) outside_frame++; if (p == 0x2000) *out = buttons; }
void hdSetDoublev(unsigned int p, const double *v) {
    if (!in_frame) outside_frame++;
    pthread_mutex_lock(&lock);
    if (p == 0x2700) memcpy(force, v, sizeof force);
    else if (p == 0x2701) memcpy(torque, v, sizeof torque);
    pthread_mutex_unlock(&lock);
}
static void *servo(void *arg) {
    (void)arg;
    struct timespec ms = {0, 1000000};
    while (running) {
        if (cb && !cb_done && cb(cb_data) == 0) cb_done = 1;
        nanosleep(&ms, 0);
    }
    return 0;
}
void hdStartScheduler(void) { running = 1; stopped = 0; pthread_create(&thread, 0, servo, 0); }
void hdStopScheduler(void) { if (running) { running = 0; pthread_join(thread, 0); } stopped = 1; }

/* Test hooks. */
void fake_set_state(const double m[16], const double v[3], const double w[3], int b) {
    pthread_mutex_lock(&lock);
    memcpy(transform, m, sizeof transform); memcpy(vel, v, sizeof vel); memcpy(angvel, w, sizeof angvel);
    buttons = b;
    pthread_mutex_unlock(&lock);
}
void fake_last_wrench(double out[6]) {
    pthread_mutex_lock(&lock);
    memcpy(out, force, sizeof force); memcpy(out + 3, torque, sizeof torque);
    pthread_mutex_unlock(&lock);
}
int fake_count(const char *what) {
    if (!strcmp(what, "frames")) return frames;
    if (!strcmp(what, "outside_frame")) return outside_frame;
    if (!strcmp(what, "enabled")) return enabled_force;
    if (!strcmp(what, "null_name")) return init_null_name;
    if (!strcmp(what, "stopped")) return stopped;
    if (!strcmp(what, "done")) return cb_done;
    return -1;
}
