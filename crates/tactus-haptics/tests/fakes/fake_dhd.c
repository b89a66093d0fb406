/* A fake Force Dimension libdhd for the driver tests: it implements the symbols the driver uses, plays
 * a device whose state the test sets, and records what it receives (IDs, forces, torques, calls).
 * Build with -DOMIT_SET_FORCE to leave dhdSetForceAndTorque out (missing-symbol test). */
#include <string.h>

static double pos[3], mat[3][3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}, lin[3], ang[3];
static double last_ft[6];
static int buttons, opened, closed, fail_reads, enabled, set_calls;
static int ids_ok = 1; /* every call so far passed ID -1 */

static void check_id(char id) { if (id != -1) ids_ok = 0; }

int dhdOpen(void) { opened++; return 0; }
int dhdClose(char id) { check_id(id); closed++; return 0; }
int dhdEnableForce(unsigned char on, char id) { check_id(id); enabled = on; return 0; }
const char *dhdErrorGetLastStr(void) { return "fake dhd: device unplugged"; }

int dhdGetPositionAndOrientationFrame(double *px, double *py, double *pz, double m[3][3], char id) {
    check_id(id);
    if (fail_reads) return -1;
    *px = pos[0]; *py = pos[1]; *pz = pos[2];
    memcpy(m, mat, sizeof mat);
    return 0;
}
int dhdGetLinearVelocity(double *x, double *y, double *z, char id) { check_id(id); *x = lin[0]; *y = lin[1]; *z = lin[2]; return 0; }
int dhdGetAngularVelocityRad(double *x, double *y, double *z, char id) { check_id(id); *x = ang[0]; *y = ang[1]; *z = ang[2]; return 0; }
int dhdGetButtonMask(char id) { check_id(id); return buttons; }
#ifndef OMIT_SET_FORCE
int dhdSetForceAndTorque(double fx, double fy, double fz, double tx, double ty, double tz, char id) {
    check_id(id);
    double v[6] = {fx, fy, fz, tx, ty, tz};
    memcpy(last_ft, v, sizeof v);
    set_calls++;
    return 0;
}
#endif

/* Test hooks. */
void fake_set_state(const double p[3], const double m[9], const double v[3], const double w[3], int b) {
    memcpy(pos, p, sizeof pos);
    for (int i = 0; i < 3; i++) for (int j = 0; j < 3; j++) mat[i][j] = m[3 * i + j];
    memcpy(lin, v, sizeof lin); memcpy(ang, w, sizeof ang);
    buttons = b;
}
void fake_last_wrench(double out[6]) { memcpy(out, last_ft, sizeof last_ft); }
void fake_fail_reads(int f) { fail_reads = f; }
int fake_count(const char *what) {
    if (!strcmp(what, "open")) return opened;
    if (!strcmp(what, "close")) return closed;
    if (!strcmp(what, "enabled")) return enabled;
    if (!strcmp(what, "set")) return set_calls;
    if (!strcmp(what, "ids_ok")) return ids_ok;
    return -1;
}
