/*
 * The embedded loop in C through include/flatfall.h: load a plan image, fly it at the
 * tracker's rate on the plant model from the plan's start posture, print the landing error
 * in degrees (and its bits, to compare with the host run: `fly_plan fly PLAN`).
 *
 *     bash examples/c/run.sh        (builds the static library, compiles this, compares)
 */
#include <inttypes.h>
#include <stdio.h>
#include <string.h>

#include "flatfall.h"

/* 180/pi as Rust's f64::to_degrees has it. */
#define DEGREES_PER_RADIAN 57.2957795130823208767981548141051703

static ff_plan plan;
static ff_controller controller;
static uint8_t bytes[65536];

static uint64_t bits(double x) {
    uint64_t b;
    memcpy(&b, &x, sizeof b);
    return b;
}

int main(int argc, char **argv) {
    if (argc != 2) {
        fprintf(stderr, "usage: %s PLAN.bin\n", argv[0]);
        return 1;
    }
    FILE *f = fopen(argv[1], "rb");
    if (!f) {
        perror(argv[1]);
        return 1;
    }
    size_t len = fread(bytes, 1, sizeof bytes, f);
    fclose(f);
    int32_t status = ff_plan_load(bytes, len, &plan);
    if (status != FF_OK) {
        fprintf(stderr, "c: ff_plan_load: status %d\n", (int)status);
        return 1;
    }
    ff_plan_info info;
    if ((status = ff_plan_get_info(&plan, &info)) != FF_OK ||
        (status = ff_controller_init(&plan, &controller)) != FF_OK) {
        fprintf(stderr, "c: init: status %d\n", (int)status);
        return 1;
    }
    ff_plant_state state;
    memset(&state, 0, sizeof state);
    memcpy(state.posture, info.start, sizeof state.posture);
    for (uint64_t k = 0; k < info.samples; k++) {
        double t = (double)k * info.sample_time;
        ff_command command;
        if ((status = ff_controller_step(&controller, t, state.posture, &command)) != FF_OK ||
            (status = ff_plant_step(&plan, &state, command.rotor_speeds,
                                    k + 1 == info.samples ? info.last_step : info.sample_time,
                                    &state)) != FF_OK) {
            fprintf(stderr, "c: sample %" PRIu64 ": status %d\n", k, (int)status);
            return 1;
        }
    }
    double planned[4], error[4];
    double t_end = info.end;
    if ((status = ff_plan_posture(&plan, t_end, planned)) != FF_OK) {
        fprintf(stderr, "c: ff_plan_posture: status %d\n", (int)status);
        return 1;
    }
    for (int i = 0; i < 4; i++) {
        error[i] = (state.posture[i] - planned[i]) * DEGREES_PER_RADIAN;
    }
    printf("c: final_error_deg %.12f %.12f %.12f %.12f\n", error[0], error[1], error[2],
           error[3]);
    printf("c: final_error_bits %016" PRIx64 " %016" PRIx64 " %016" PRIx64 " %016" PRIx64 "\n",
           bits(error[0]), bits(error[1]), bits(error[2]), bits(error[3]));
    /* The interface refuses what it must: no plan, a corrupted image (which leaves no plan
       behind), storage it did not fill, a step that is not the flight's next sample. */
    static ff_controller blank;
    char reason[256];
    double measured[4] = {0};
    ff_command command;
    memcpy(measured, info.start, sizeof measured);
    int32_t past_landing = ff_controller_step(&controller, t_end, measured, &command);
    int32_t fresh = ff_controller_init(&plan, &controller);
    int32_t between = ff_controller_step(&controller, 0.5 * info.sample_time, measured, &command);
    int32_t first = ff_controller_step(&controller, 0.0, measured, &command);
    int32_t skipped = ff_controller_step(&controller, 2.0 * info.sample_time, measured, &command);
    int32_t again = ff_controller_step(&controller, 0.0, measured, &command);
    bytes[len / 2] ^= 1;
    if (past_landing != FF_ERR_TIME || fresh != FF_OK || between != FF_ERR_TIME ||
        first != FF_OK || skipped != FF_ERR_TIME || again != FF_ERR_TIME ||
        ff_plan_load(NULL, len, &plan) != FF_ERR_NULL ||
        ff_plan_load(bytes, len, &plan) != FF_ERR_FORMAT ||
        ff_plan_explain(bytes, len, reason, sizeof reason) != FF_ERR_FORMAT ||
        strstr(reason, "CRC-32") == NULL ||
        ff_plan_explain(bytes, 10, reason, 8) != FF_ERR_FORMAT || strlen(reason) != 7 ||
        ff_plan_get_info(&plan, &info) != FF_ERR_UNINITIALISED ||
        ff_controller_step(&blank, 0.0, measured, &command) != FF_ERR_UNINITIALISED ||
        ff_controller_step(&controller, info.sample_time, NULL, &command) != FF_ERR_NULL) {
        fprintf(stderr, "c: a bad argument was not refused (last reason: %s)\n", reason);
        return 1;
    }
    return 0;
}
