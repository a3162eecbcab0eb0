/* A literal port of the paper's Algorithm 1 (O(N^2)), in double, with
 * eq. 12's 2 delta^2 in the Gaussian. A test and benchmark oracle only:
 * never part of the library. */
#ifndef SM_ALG1_H
#define SM_ALG1_H

/* Likelihood P of reading z for a cone of n cells in beam order; the
 * gradient dP/da_i into dP_da[n]. z >= z_max is the no-echo case. */
double alg1_cone(const double *a, const double *p_hit, const double *d,
                 int n, double z, double z_max, double delta, double *dP_da,
                 double *scratch /* n doubles */);

/* The same cone under a sensor's failure mixture P' = c + w P (see
 * sm_fm_cone_mixture): returns P', d log P' / da_i into dlogP_da[n]. */
double alg1_mixture(const double *a, const double *p_hit, const double *d,
                    int n, double z, double z_min, double z_max, double delta,
                    double p_miss, double p_random, double *dlogP_da,
                    double *scratch /* n doubles */);

#endif
