/* Algorithm 1 of Ma et al., line by line (see alg1.h). */
#include <math.h>
#include "alg1.h"

double alg1_cone(const double *a, const double *p_hit, const double *d,
                 int n, double z, double z_max, double delta, double *dP_da,
                 double *dPunhit_da)
{
    const double pi = 3.14159265358979323846;
    double P = 0.0, Punhit = 1.0;
    int i, j;
    for (i = 0; i < n; i++) {
        dP_da[i] = 0.0;
        dPunhit_da[i] = 0.0;
    }
    for (i = 0; i < n; i++) {
        double N = 1.0 / sqrt(2.0 * pi * delta * delta) *
                   exp(-(z - d[i]) * (z - d[i]) / (2.0 * delta * delta));
        double r = 1.0 / (1.0 + exp(-a[i]));
        if (isinf(z))
            N = 0.0;
        P += N * Punhit * p_hit[i] * r;
        dP_da[i] = N * Punhit * p_hit[i] * r * (1.0 - r);
        for (j = 0; j < i; j++)
            dP_da[j] += N * r * p_hit[i] * dPunhit_da[j];
        dPunhit_da[i] = Punhit * (-p_hit[i]) * r * (1.0 - r);
        Punhit = Punhit * (1.0 - p_hit[i] * r);
        for (j = 0; j < i; j++)
            dPunhit_da[j] = dPunhit_da[j] * (1.0 - p_hit[i] * r);
    }
    if (z >= z_max) {
        P += Punhit;
        for (i = 0; i < n; i++)
            dP_da[i] += dPunhit_da[i];
    }
    return P;
}

double alg1_mixture(const double *a, const double *p_hit, const double *d,
                    int n, double z, double z_min, double z_max, double delta,
                    double p_miss, double p_random, double *dlogP_da,
                    double *scratch)
{
    /* The failure mixture written out (docs/model.md): with probability
     * p_miss a no-echo, with p_random a reading uniform on [z_min, z_max),
     * otherwise the cone model. */
    double w = 1.0 - p_miss - p_random;
    double c = z >= z_max ? p_miss : p_random / (z_max - z_min);
    double P = alg1_cone(a, p_hit, d, n, z, z_max, delta, dlogP_da, scratch);
    double mix = c + w * P;
    int i;
    for (i = 0; i < n; i++)
        dlogP_da[i] = mix > 0.0 ? w * dlogP_da[i] / mix : 0.0;
    return mix;
}
