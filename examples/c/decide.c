/*
 * Decide with a SapSom policy artifact from C, through include/sapsom.h.
 *
 *   decide POLICY STATES [EXPECTED [REPEATS]]
 *
 * POLICY is an artifact written by Planner.save_policy or
 * ContinuousPlanner.save_policy (Python) or Planner::save_policy (Rust);
 * STATES holds little-endian float32 states, D per row; EXPECTED (optional)
 * the decisions to compare with: one action byte per state for a discrete
 * policy, M little-endian float32 components per state for a continuous one
 * (a component v matches the expected e when |v - e| <= 1e-6 |e|). Prints
 * every decision's agreement, then the time of one decision over REPEATS
 * passes (default 1000). Exits 0 when every decision matches, 1 otherwise, 2
 * on a usage or file error.
 *
 * Build (after `cargo build --release -p sapsom_capi`):
 *   gcc -O2 -std=c11 -Wall -Wextra -Werror -Iinclude examples/c/decide.c \
 *       target/release/libsapsom_capi.a -lpthread -ldl -lm -o decide
 */
#define _POSIX_C_SOURCE 199309L
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>

#include "read_file.h"
#include "sapsom.h"

/* Relative tolerance of a continuous component. */
#define RELATIVE 1e-6f
/* Components of a continuous action this program decides (the C ABI has no limit). */
#define MAX_COMPONENTS 64

/* One decision for the state at `u`: the action in *action (discrete) or the
   components in out (continuous). */
static int decide_one(const SapsomPolicy *policy, int continuous, const float *u, size_t dim,
                      uint32_t *action, float *out, size_t m) {
    return continuous ? sapsom_policy_decide_continuous(policy, u, dim, out, m)
                      : sapsom_policy_decide(policy, u, dim, action);
}

static double seconds(void) {
    struct timespec t;
    clock_gettime(CLOCK_MONOTONIC, &t);
    return (double)t.tv_sec + 1e-9 * (double)t.tv_nsec;
}

int main(int argc, char **argv) {
    if (argc < 3 || argc > 5) {
        fprintf(stderr, "usage: %s POLICY STATES [EXPECTED [REPEATS]]\n", argv[0]);
        return 2;
    }
    size_t policy_len = 0, states_len = 0, expected_len = 0;
    unsigned char *policy_bytes = read_file(argv[1], &policy_len);
    unsigned char *states_bytes = read_file(argv[2], &states_len);
    unsigned char *expected = argc > 3 ? read_file(argv[3], &expected_len) : NULL;
    long repeats = argc > 4 ? atol(argv[4]) : 1000;
    if (policy_bytes == NULL || states_bytes == NULL || (argc > 3 && expected == NULL)) {
        return 2;
    }

    SapsomPolicy *policy = NULL;
    int rc = sapsom_policy_load(policy_bytes, policy_len, &policy);
    free(policy_bytes); /* the library keeps its own copy */
    if (rc != SAPSOM_OK) {
        fprintf(stderr, "%s: %s (code %d)\n", argv[1], sapsom_error_message(rc), rc);
        return 2;
    }
    size_t dim = sapsom_policy_dim(policy);
    int continuous = sapsom_policy_kind(policy) == SAPSOM_KIND_CONTINUOUS_LQR;
    size_t m = continuous ? sapsom_policy_n_actions(policy) : 0;
    size_t per_state = continuous ? m * sizeof(float) : 1;
    size_t n = states_len / (sizeof(float) * dim);
    if (m > MAX_COMPONENTS || n * sizeof(float) * dim != states_len ||
        (expected && expected_len != n * per_state)) {
        fprintf(stderr,
                "%zu bytes of states (D = %zu) and %zu expected bytes (%zu per state) do not "
                "match\n",
                states_len, dim, expected_len, per_state);
        sapsom_policy_free(policy);
        return 2;
    }
    /* Little-endian float32 rows: the host's floats on every target this
       library supports (sapsom_policy_load refuses big-endian hosts). */
    const float *states = (const float *)(void *)states_bytes;
    const float *expected_f = (const float *)(void *)expected;

    size_t matching = 0, reported = 0;
    float out[MAX_COMPONENTS];
    for (size_t k = 0; k < n; k++) {
        uint32_t action = 0;
        rc = decide_one(policy, continuous, states + k * dim, dim, &action, out, m);
        if (rc != SAPSOM_OK) {
            fprintf(stderr, "state %zu: %s\n", k, sapsom_error_message(rc));
            sapsom_policy_free(policy);
            return 2;
        }
        int ok = 1;
        if (expected && continuous) {
            for (size_t i = 0; i < m; i++) {
                float e = expected_f[k * m + i];
                ok &= fabsf(out[i] - e) <= RELATIVE * fabsf(e);
            }
        } else if (expected) {
            ok = action == expected[k];
        }
        if (ok) {
            matching++;
        } else if (reported++ < 10) {
            if (continuous) {
                fprintf(stderr, "state %zu: component 0 %.9g, expected %.9g\n", k, out[0],
                        expected_f[k * m]);
            } else {
                fprintf(stderr, "state %zu: action %u, expected %u\n", k, action, expected[k]);
            }
        }
    }
    printf("units %zu, dim %zu, actions %zu\n", sapsom_policy_n_units(policy), dim,
           sapsom_policy_n_actions(policy));
    printf("decisions %zu, matching %zu\n", n, matching);

    double sink = 0.0;
    double start = seconds();
    for (long r = 0; r < repeats; r++) {
        for (size_t k = 0; k < n; k++) {
            uint32_t action = 0;
            decide_one(policy, continuous, states + k * dim, dim, &action, out, m);
            sink += continuous ? out[0] : action;
        }
    }
    double elapsed = seconds() - start;
    double decisions = (double)repeats * (double)n;
    if (decisions > 0) {
        printf("ns per decision %.1f (%.0f decisions, checksum %g)\n", 1e9 * elapsed / decisions,
               decisions, sink);
    }
    sapsom_policy_free(policy);
    free(states_bytes);
    free(expected);
    return matching == n ? 0 : 1;
}
