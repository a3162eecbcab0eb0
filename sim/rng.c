/* The one generator of the simulation and the C tests: splitmix64, so a
 * seed fixes every reading on every platform. */
#include <math.h>
#include "sim.h"

void sim_rng_seed(sim_rng *r, uint64_t seed)
{
    const sim_rng seeded = SIM_RNG_INIT(seed);
    *r = seeded;
}

uint64_t sim_rng_u64(sim_rng *r)
{
    uint64_t z = (r->s += 0x9E3779B97F4A7C15ull);
    z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
    z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
    return z ^ (z >> 31);
}

double sim_rng_uniform(sim_rng *r) { return (double)(sim_rng_u64(r) >> 11) * 0x1.0p-53; }

double sim_rng_normal(sim_rng *r)
{
    /* Box-Muller; the second value is dropped to keep the stream simple. */
    double u1 = sim_rng_uniform(r), u2 = sim_rng_uniform(r);
    return sqrt(-2.0 * log(1.0 - u1)) * cos(6.283185307179586 * u2);
}
