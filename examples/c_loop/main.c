/* A fixed-step servo loop calling the generated compensator.
 *
 * Build (see the Makefile): export a model with
 *     piezotrack export --model model.ptk --format c --out build
 * then compile this file with build/pzcomp.c. Run it to print the first cycles.
 *
 * On a controller, the body of the for-loop is the timer interrupt at the loop
 * rate: read the next desired position, call pzcomp_step, and hand the result
 * to the closed loop as its reference. Everything pzcomp needs lives in `comp`.
 */
#include <math.h>
#include <stdio.h>

#include "pzcomp.h"

static pzcomp_state comp; /* caller-owned, no allocation; static keeps it off the stack */

/* The desired trajectory, known PZCOMP_PREVIEW samples ahead (here: a formula). */
static double desired_at(long k)
{
    double t = (double)k / PZCOMP_LOOP_RATE_HZ;
    return 30.0 + 10.0 * sin(2.0 * 3.141592653589793 * 15.0 * t);
}

int main(void)
{
    long k, cycles = 2000;
    pzcomp_init(&comp);
    pzcomp_reset(&comp, (pzcomp_real)desired_at(0)); /* at rest at the first position */

    for (k = 0; k < cycles + PZCOMP_PREVIEW; k++) {
        /* feed the sample PZCOMP_PREVIEW cycles ahead of the one being played ... */
        pzcomp_real reference = pzcomp_step(&comp, (pzcomp_real)desired_at(k));
        long played = k - PZCOMP_PREVIEW; /* ... the reference belongs to this sample */
        if (played >= 0 && played % 200 == 0)
            printf("cycle %5ld  desired %8.4f um  reference %8.4f um\n", played,
                   desired_at(played), (double)reference);
    }
    printf("preview %d cycles (%.1f ms), %lu bad desired samples\n", PZCOMP_PREVIEW,
           1e3 * PZCOMP_PREVIEW / PZCOMP_LOOP_RATE_HZ, comp.faults);
    return 0;
}
