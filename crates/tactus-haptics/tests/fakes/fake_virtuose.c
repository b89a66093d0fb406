/* A fake Haption VirtuoseAPI: floats in the vendor frame, a record of the command type, the time step
 * and the forces set. */
#include <string.h>

static float position[7] = {0, 0, 0, 0, 0, 0, 1}, speed[6], force[6];
static int command_type = -1, power = -1, closed, ctx_token, open_ok = 1, buttons;
static float time_step;
static char address[64];

void *virtOpen(const char *a) {
    strncpy(address, a ? a : "", sizeof address - 1);
    return open_ok ? (void *)&ctx_token : 0;
}
int virtClose(void *c) { if (c != &ctx_token) return -1; closed++; return 0; }
int virtSetCommandType(void *c, int t) { if (c != &ctx_token) return -1; command_type = t; return 0; }
int virtSetTimeStep(void *c, float s) { if (c != &ctx_token) return -1; time_step = s; return 0; }
int virtSetPowerOn(void *c, int on) { if (c != &ctx_token) return -1; power = on; return 0; }
int virtGetPosition(void *c, float *p) { if (c != &ctx_token) return -1; memcpy(p, position, sizeof position); return 0; }
int virtGetSpeed(void *c, float *s) { if (c != &ctx_token) return -1; memcpy(s, speed, sizeof speed); return 0; }
int virtSetForce(void *c, float *f) { if (c != &ctx_token) return -1; memcpy(force, f, sizeof force); return 0; }
int virtGetButton(void *c, int i, int *state) { if (c != &ctx_token) return -1; *state = (buttons >> i) & 1; return 0; }
int virtGetErrorCode(void *c) { (void)c; return 42; }
const char *virtGetErrorMessage(int code) { return code == 42 ? "fake virtuose: controller not found" : "?"; }

/* Test hooks. */
void fake_set_state(const float p[7], const float s[6], int b) { memcpy(position, p, sizeof position); memcpy(speed, s, sizeof speed); buttons = b; }
void fake_last_wrench(float out[6]) { memcpy(out, force, sizeof force); }
void fake_set_open_ok(int ok) { open_ok = ok; }
float fake_time_step(void) { return time_step; }
const char *fake_address(void) { return address; }
int fake_count(const char *what) {
    if (!strcmp(what, "command_type")) return command_type;
    if (!strcmp(what, "power")) return power;
    if (!strcmp(what, "close")) return closed;
    return -1;
}
