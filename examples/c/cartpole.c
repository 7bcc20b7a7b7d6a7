/*
 * A closed loop in C: gymnasium's CartPole, written in C, balanced by a SapSom
 * policy artifact through include/sapsom.h.
 *
 *   cartpole POLICY [EPISODES [STEPS [SEED [MIN_BALANCED]]]]
 *
 * POLICY is a discrete policy artifact (for example the lqr artifact that
 * `sapsom solve CartPole-v1 --out DIR` writes to DIR/policy.bin). Runs
 * EPISODES episodes (default 20) of at most STEPS steps (default 10000) from
 * resets drawn with SEED (default 0), prints how many reached STEPS and the
 * mean time of one sapsom_policy_decide call, and exits 0 when at least
 * MIN_BALANCED episodes (default EPISODES) did, 1 when fewer did, 2 on a usage,
 * file or library error.
 *
 * The physics are gymnasium 1.x's CartPole-v1, in double and in its order of
 * operations (explicit Euler, tau = 0.02 s, force +-10 N); an episode ends when
 * |x| > 2.4 or |theta| > 12 degrees. The policy sees the state cast to float,
 * as gymnasium's observation is. Resets are uniform in [-0.05, 0.05) per
 * component from a splitmix64 stream of SEED (not numpy's generator).
 *
 * Build (after `cargo build --release -p sapsom_capi`):
 *   gcc -O2 -std=c11 -Wall -Wextra -Werror -Iinclude examples/c/cartpole.c \
 *       target/release/libsapsom_capi.a -lpthread -ldl -lm -o cartpole
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "read_file.h"
#include "sapsom.h"

#define GRAVITY 9.8
#define MASSCART 1.0
#define MASSPOLE 0.1
#define TOTAL_MASS (MASSPOLE + MASSCART)
#define LENGTH 0.5 /* half the pole's length */
#define POLEMASS_LENGTH (MASSPOLE * LENGTH)
#define FORCE_MAG 10.0
#define TAU 0.02
#define X_THRESHOLD 2.4
#define THETA_THRESHOLD (12.0 * 2.0 * 3.141592653589793 / 360.0)

/* One step of gymnasium's CartPole: s = (x, x_dot, theta, theta_dot). */
static void step(double s[4], unsigned action) {
    double force = action == 1 ? FORCE_MAG : -FORCE_MAG;
    double c = cos(s[2]), sn = sin(s[2]);
    double temp = (force + POLEMASS_LENGTH * (s[3] * s[3]) * sn) / TOTAL_MASS;
    double thetaacc =
        (GRAVITY * sn - c * temp) / (LENGTH * (4.0 / 3.0 - MASSPOLE * (c * c) / TOTAL_MASS));
    double xacc = temp - POLEMASS_LENGTH * thetaacc * c / TOTAL_MASS;
    s[0] = s[0] + TAU * s[1];
    s[1] = s[1] + TAU * xacc;
    s[2] = s[2] + TAU * s[3];
    s[3] = s[3] + TAU * thetaacc;
}

static int terminated(const double s[4]) {
    return s[0] < -X_THRESHOLD || s[0] > X_THRESHOLD || s[2] < -THETA_THRESHOLD ||
           s[2] > THETA_THRESHOLD;
}

/* splitmix64, uniform in [-0.05, 0.05). */
static double reset_component(uint64_t *state) {
    uint64_t z = (*state += 0x9e3779b97f4a7c15ULL);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
    z ^= z >> 31;
    return -0.05 + 0.1 * (double)(z >> 11) / 9007199254740992.0;
}

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc < 2 || argc > 6) {
        fprintf(stderr, "usage: %s POLICY [EPISODES [STEPS [SEED [MIN_BALANCED]]]]\n", argv[0]);
        return 2;
    }
    long episodes = argc > 2 ? atol(argv[2]) : 20;
    long steps = argc > 3 ? atol(argv[3]) : 10000;
    uint64_t seed = argc > 4 ? strtoull(argv[4], NULL, 10) : 0;
    long needed = argc > 5 ? atol(argv[5]) : episodes;
    if (episodes < 1 || steps < 1) {
        fprintf(stderr, "EPISODES and STEPS must be positive\n");
        return 2;
    }
    size_t len = 0;
    unsigned char *bytes = read_file(argv[1], &len);
    if (bytes == NULL) {
        return 2;
    }
    SapsomPolicy *policy = NULL;
    int32_t rc = sapsom_policy_load(bytes, len, &policy);
    free(bytes);
    if (rc != SAPSOM_OK) {
        fprintf(stderr, "%s: %s\n", argv[1], sapsom_error_message(rc));
        return 2;
    }
    if (sapsom_policy_dim(policy) != 4 || sapsom_policy_kind(policy) == SAPSOM_KIND_CONTINUOUS_LQR) {
        fprintf(stderr, "%s: not a discrete policy of CartPole's 4 components\n", argv[1]);
        sapsom_policy_free(policy);
        return 2;
    }
    uint64_t stream = seed;
    long balanced = 0;
    double decide_s = 0.0;
    long decisions = 0;
    for (long e = 0; e < episodes; e++) {
        double s[4];
        for (int i = 0; i < 4; i++) {
            s[i] = reset_component(&stream);
        }
        long t = 0;
        for (; t < steps; t++) {
            float u[4] = {(float)s[0], (float)s[1], (float)s[2], (float)s[3]};
            uint32_t action = 0;
            double started = seconds();
            rc = sapsom_policy_decide(policy, u, 4, &action);
            decide_s += seconds() - started;
            decisions++;
            if (rc != SAPSOM_OK) {
                fprintf(stderr, "decide: %s\n", sapsom_error_message(rc));
                sapsom_policy_free(policy);
                return 2;
            }
            step(s, action);
            if (terminated(s)) {
                t++;
                break;
            }
        }
        balanced += t == steps && !terminated(s);
        printf("episode %ld: %ld steps\n", e, t);
    }
    sapsom_policy_free(policy);
    printf("balanced %ld of %ld episodes for %ld steps (seed %llu); %.0f ns per decision\n",
           balanced, episodes, steps, (unsigned long long)seed, 1e9 * decide_s / (double)decisions);
    return balanced >= needed ? 0 : 1;
}
