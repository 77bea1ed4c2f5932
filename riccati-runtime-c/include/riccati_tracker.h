/* The tracker of riccati-runtime for C and C++, written by cbindgen from
   riccati-runtime-c/src/lib.rs (the crate's tests check it is fresh). */

#ifndef RICCATI_TRACKER_H
#define RICCATI_TRACKER_H

#include <stddef.h>
#include <stdint.h>

/**
 * What a call did.
 */
typedef enum drc_status {
  /**
   * Done.
   */
  DRC_OK = 0,
  /**
   * A pointer was NULL, or a length is not the arm's size.
   */
  DRC_BAD_ARGUMENT = 1,
  /**
   * The arm or mode value is not one of the enum's.
   */
  DRC_UNKNOWN = 2,
  /**
   * A state, reference or dt is not finite (or dt ≤ 0).
   */
  DRC_NOT_FINITE = 3,
  /**
   * No gain that provably stabilizes the arm here was found (for more
   * than `max_degraded` consecutive ticks, on a step).
   */
  DRC_NOT_STABILIZABLE = 4,
  /**
   * The Riccati solve did not settle within its bounds.
   */
  DRC_NO_CONVERGENCE = 5,
  /**
   * Any other refusal of the tracker (weights, limits, the model not
   * finite at this state).
   */
  DRC_REFUSED = 6,
} drc_status;

/**
 * The arms of the `generated` crate a tracker can be made for.
 */
typedef enum drc_arm {
  /**
   * The paper's 3-DOF cylindrical arm.
   */
  DRC_ARM_CYLINDRICAL = 0,
  /**
   * Franka Emika Panda, 7 joints.
   */
  DRC_ARM_PANDA = 1,
  /**
   * Planar 2R arm.
   */
  DRC_ARM_PLANAR2 = 2,
  /**
   * PUMA 560, 6 joints.
   */
  DRC_ARM_PUMA560 = 3,
  /**
   * SCARA, 3 joints.
   */
  DRC_ARM_SCARA = 4,
  /**
   * Planar 2R arm on a tilted base.
   */
  DRC_ARM_TILTED2 = 5,
  /**
   * Universal Robots UR5, 6 joints.
   */
  DRC_ARM_UR5 = 6,
  /**
   * Unitree Z1, 6 joints.
   */
  DRC_ARM_Z1 = 7,
} drc_arm;

/**
 * How the tracker keeps its Riccati matrix ([`riccati_runtime::Mode`]).
 */
typedef enum drc_mode {
  /**
   * The discrete algebraic Riccati equation every tick (the default).
   */
  DRC_MODE_DISCRETE = 0,
  /**
   * The continuous algebraic Riccati equation every tick.
   */
  DRC_MODE_SDRE = 1,
  /**
   * One implicit step of the Riccati flow per tick.
   */
  DRC_MODE_FLOW = 2,
} drc_mode;

/**
 * A tracker (opaque to C).
 */
typedef struct drc_tracker drc_tracker;

#ifdef __cplusplus
extern "C" {
#endif // __cplusplus

/**
 * The arm's number of joints (the length of q, q̈_d and u; the state has
 * twice as many entries), or 0 for an unknown arm.
 */
size_t drc_arm_dof(uint32_t arm);

/**
 * Creates a tracker of `arm` at state `x0` (`x0_len` = 2·DOF entries, x
 * = [q, q̇]) in `mode`, with the module's default parameters and
 * weights, and stores it in `*out` (which is left untouched on failure).
 * Free it with [`drc_tracker_free`].
 *
 * # Safety
 * `x0` points to `x0_len` readable doubles and `out` to a writable
 * pointer, or either is NULL (refused).
 */
enum drc_status drc_tracker_new(uint32_t arm,
                                uint32_t mode,
                                const double *x0,
                                size_t x0_len,
                                struct drc_tracker **out);

/**
 * One control tick: the torque `u` (`u_len` = DOF) for state `x`
 * (2·DOF), reference `x_ref` (2·DOF) and `qdd` (q̈_d, DOF), `dt` seconds
 * after the previous tick. On any status but `DRC_OK` the tracker and
 * `u` are unchanged.
 *
 * # Safety
 * `t` comes from [`drc_tracker_new`] and was not freed; each array
 * pointer points to its length's readable (for `u`, writable) doubles.
 * NULL pointers are refused.
 */
enum drc_status drc_tracker_step(struct drc_tracker *t,
                                 const double *x,
                                 size_t x_len,
                                 const double *x_ref,
                                 size_t x_ref_len,
                                 const double *qdd,
                                 size_t qdd_len,
                                 double dt,
                                 double *u,
                                 size_t u_len);

/**
 * The number of joints of a tracker (0 for NULL).
 *
 * # Safety
 * `t` is NULL or comes from [`drc_tracker_new`] and was not freed.
 */
size_t drc_tracker_dof(const struct drc_tracker *t);

/**
 * Frees a tracker (NULL is ignored).
 *
 * # Safety
 * `t` is NULL or comes from [`drc_tracker_new`] and was not freed before.
 */
void drc_tracker_free(struct drc_tracker *t);

#ifdef __cplusplus
}  // extern "C"
#endif  // __cplusplus

#endif  /* RICCATI_TRACKER_H */
