/*
 * flatfall C interface (Rust feature `capi`): load a plan image written by `Plan.export()` or
 * `flatfall export`, step the tracker (the flat-output PD on theta and phi with the plan's
 * hinge rate, 1 kHz) and the plant model of the plan's device.
 *
 * Build the static library with
 *     cargo rustc --release --lib --features capi --crate-type staticlib
 * and link target/release/libflatfall.a (with -lpthread -ldl -lm; see examples/c/run.sh).
 *
 * Every function returns FF_OK (0) or a negative status and writes its results through
 * out-pointers; none allocates, none panics or aborts. Angles in rad, speeds in rad/s, times
 * in s. An ff_plan or ff_controller is storage the caller owns (static, stack or heap); only
 * ff_plan_load and ff_controller_init fill it, and the other functions refuse storage they
 * did not fill (FF_ERR_UNINITIALISED). The arithmetic is the same as the firmware's and the
 * host's (no fused multiply-add), so a C loop lands on the same bits.
 */
#ifndef FLATFALL_H
#define FLATFALL_H

#include <stddef.h>
#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define FF_OK 0
#define FF_ERR_NULL (-1)          /* a pointer argument was NULL */
#define FF_ERR_FORMAT (-2)        /* not a valid plan image (wrong magic, version, length, checksum, number) */
#define FF_ERR_UNINITIALISED (-3) /* storage not filled by ff_plan_load / ff_controller_init */
#define FF_ERR_MODEL (-4)         /* singular posture, non-finite input or diverged step */
#define FF_ERR_TIME (-5)          /* ff_controller_step not at the flight's next sample time */

#define FF_PLAN_WORDS 512
#define FF_CONTROLLER_WORDS 768

/* Command flags (ff_command.flags). */
#define FF_FLAG_SATURATED 1u
#define FF_FLAG_HINGE_LIMITED 2u
#define FF_FLAG_DECOUPLING_SINGULAR 4u

typedef struct ff_plan { uint64_t words[FF_PLAN_WORDS]; } ff_plan;
typedef struct ff_controller { uint64_t words[FF_CONTROLLER_WORDS]; } ff_controller;

typedef struct ff_plan_info {
    double duration;     /* T */
    double sample_time;  /* the tracker's sample time */
    uint64_t samples;    /* steps of a flight: sample k at k * sample_time for k < samples */
    double last_step;    /* the last step, sample_time or less where it does not divide T */
    double end;          /* the landing: the time after the last step */
    double start[4];     /* (psi, theta, phi, theta3) at t = 0 */
} ff_plan_info;

typedef struct ff_command {
    double rotor_speeds[3]; /* (theta1_dot, theta2_dot, theta3_dot) to hold until the next sample */
    double flat_error[3];   /* e = y_d - y */
    double scale;           /* saturation scale, 1 when no limit was hit */
    uint32_t flags;         /* FF_FLAG_* */
} ff_command;

typedef struct ff_plant_state {
    double posture[4];      /* (psi, theta, phi, theta3) */
    double rotor_angles[2]; /* (theta1, theta2) */
    double speeds[3];       /* delivered (theta1_dot, theta2_dot, theta3_dot) */
} ff_plant_state;

/* Read the plan image of len bytes at bytes into *out. On FF_ERR_FORMAT *out holds no plan
   (any plan it held before is gone). */
int32_t ff_plan_load(const uint8_t *bytes, size_t len, ff_plan *out);
/* Why len bytes are not a plan image (truncated, magic, version, checksum, which field): a
   NUL-terminated message of at most capacity bytes (cut to fit; 256 holds any). FF_OK and ""
   for a valid image, FF_ERR_FORMAT with the reason. */
int32_t ff_plan_explain(const uint8_t *bytes, size_t len, char *message, size_t capacity);
/* Duration, sample time, samples and start posture of a loaded plan. */
int32_t ff_plan_get_info(const ff_plan *plan, ff_plan_info *out);
/* The planned posture (4 doubles) at time t. */
int32_t ff_plan_posture(const ff_plan *plan, double t, double out[4]);
/* A tracker for the plan, starting at t = 0 (it keeps its own copy of the plan). */
int32_t ff_controller_init(const ff_plan *plan, ff_controller *out);
/* One sample at time t with the measured posture (4 doubles); unchanged on an error. The
   tracker integrates over the sample time, so t must be the flight's next sample, k *
   sample_time (ff_plan_info): the first step at any k < samples, each next one at k + 1, none
   past samples - 1; FF_ERR_TIME otherwise. */
int32_t ff_controller_step(ff_controller *controller, double t, const double measured[4],
                           ff_command *out);
/* One RK4 step of the plant model (ideal actuators) over dt with command (3 doubles) held;
   out may be state. */
int32_t ff_plant_step(const ff_plan *plan, const ff_plant_state *state, const double command[3],
                      double dt, ff_plant_state *out);

#ifdef __cplusplus
}
#endif

#endif /* FLATFALL_H */
