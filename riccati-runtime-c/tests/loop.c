/* The 2 s closed loop of the C ABI test: the tracker (riccati_tracker.h)
 * controls the cylindrical arm from the paper's x0 along its x_d(t) at
 * 1 kHz in the mode given as argv[1] (0 discrete, 1 sdre, 2 flow); the
 * plant is the generated C module's dynamics (cylindrical.h), one RK4 step
 * per tick. Prints the torques of ticks 0, 1, 10, 100, 1000, 1999 and the
 * final state, one number per line (%.17g). Also checks that bad
 * arguments are refused. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include "cylindrical.h"
#include "riccati_tracker.h"

static void rk4(const double x[6], const double u[3], double dt, double out[6]) {
    const cylindrical_params *p = &CYLINDRICAL_DEFAULT_PARAMS;
    double k1[6], k2[6], k3[6], k4[6], y[6];
    int i;
    cylindrical_dynamics(p, x, u, k1);
    for (i = 0; i < 6; i++) y[i] = x[i] + 0.5 * dt * k1[i];
    cylindrical_dynamics(p, y, u, k2);
    for (i = 0; i < 6; i++) y[i] = x[i] + 0.5 * dt * k2[i];
    cylindrical_dynamics(p, y, u, k3);
    for (i = 0; i < 6; i++) y[i] = x[i] + dt * k3[i];
    cylindrical_dynamics(p, y, u, k4);
    for (i = 0; i < 6; i++) out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
}

int main(int argc, char **argv) {
    unsigned mode = argc > 1 ? (unsigned)atoi(argv[1]) : 0;
    double x[6] = {0.5, 2.25, 0.75, 0.0, 0.0, 0.0};
    drc_tracker *t = NULL;
    int k, i;
    /* refusals: NULL, wrong lengths, unknown arm and mode */
    if (drc_tracker_new(DRC_ARM_CYLINDRICAL, mode, NULL, 6, &t) != DRC_BAD_ARGUMENT) return 10;
    if (drc_tracker_new(DRC_ARM_CYLINDRICAL, mode, x, 5, &t) != DRC_BAD_ARGUMENT) return 11;
    if (drc_tracker_new(99, mode, x, 6, &t) != DRC_UNKNOWN || t != NULL) return 12;
    if (drc_tracker_new(DRC_ARM_CYLINDRICAL, 7, x, 6, &t) != DRC_UNKNOWN) return 13;
    if (drc_arm_dof(DRC_ARM_PANDA) != 7 || drc_arm_dof(99) != 0) return 14;
    if (drc_tracker_new(DRC_ARM_CYLINDRICAL, mode, x, 6, &t) != DRC_OK) return 15;
    if (drc_tracker_dof(t) != 3) return 16;
    for (k = 0; k < 2000; k++) {
        double tt = k * 1e-3, s = sin(tt), c = cos(tt);
        double x_ref[6] = {s, 1.0 + c, 1.0 + s, c, -s, c};
        double qdd[3] = {-s, -c, -s};
        double u[3] = {0.0, 0.0, 0.0}, next[6];
        drc_status st;
        if (k == 0) {
            double bad[6] = {NAN, 0, 0, 0, 0, 0};
            if (drc_tracker_step(t, bad, 6, x_ref, 6, qdd, 3, 1e-3, u, 3) != DRC_NOT_FINITE) return 17;
            if (drc_tracker_step(t, x, 6, x_ref, 6, qdd, 2, 1e-3, u, 3) != DRC_BAD_ARGUMENT) return 18;
            if (drc_tracker_step(t, x, 6, x_ref, 6, qdd, 3, -1.0, u, 3) != DRC_NOT_FINITE) return 19;
            if (u[0] != 0.0) return 20;
        }
        st = drc_tracker_step(t, x, 6, x_ref, 6, qdd, 3, 1e-3, u, 3);
        if (st != DRC_OK) {
            fprintf(stderr, "tick %d: status %d\n", k, (int)st);
            return 2;
        }
        if (k == 0 || k == 1 || k == 10 || k == 100 || k == 1000 || k == 1999)
            for (i = 0; i < 3; i++) printf("%.17g\n", u[i]);
        rk4(x, u, 1e-3, next);
        for (i = 0; i < 6; i++) x[i] = next[i];
    }
    for (i = 0; i < 6; i++) printf("%.17g\n", x[i]);
    drc_tracker_free(t);
    drc_tracker_free(NULL);
    return 0;
}
