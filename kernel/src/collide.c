/*
 * collide.c -- the checked public form of the collision rule (the rule itself is in collide.h).
 */
#include <math.h>

#include "internal.h"

int rg_collide(const rg_params *params, const double n[3], double v1[3], double v2[3],
               double w1[3], double w2[3], rg_collision *info, char *msg, size_t msg_len)
{
    if (msg != NULL && msg_len > 0)
        msg[0] = '\0';
    if (params == NULL || n == NULL || v1 == NULL || v2 == NULL || w1 == NULL || w2 == NULL) {
        if (msg != NULL && msg_len > 0)
            snprintf(msg, msg_len, "rg_collide: NULL argument");
        return RG_ERR_ARG;
    }
    int rc = rg_check_rule_params(params, msg, msg_len);
    if (rc != RG_OK)
        return rc;
    double len = sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
    if (!(len > 0.0) || !isfinite(len)) {
        if (msg != NULL && msg_len > 0)
            snprintf(msg, msg_len, "n: must be a finite non-zero vector");
        return RG_ERR_ARG;
    }
    double unit[3] = {n[0] / len, n[1] / len, n[2] / len};
    rg_rule rule = rg_rule_of(params);
    double beta, cos_gamma;
    int branch = rg_rule_apply(&rule, unit, v1, v2, w1, w2, &beta, &cos_gamma);
    if (info != NULL) {
        info->beta = beta;
        info->branch = branch;
        info->gamma = acos(fmax(-1.0, fmin(0.0, cos_gamma)));
    }
    return RG_OK;
}
