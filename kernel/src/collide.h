/*
 * collide.h -- Walton's collision rule for two equal rough spheres (paper section 2), with the
 * roughness floor beta_min and the cohesion-modified Coulomb law of section 4.  Inline, because
 * the event loop applies it at every collision; rg_collide() in collide.c is the checked public
 * wrapper.  Units: a = m = 1.
 */
#ifndef RG_COLLIDE_H
#define RG_COLLIDE_H

#include <math.h>

#include "roughgas.h"

/* A collision rule with its constants folded once. */
typedef struct rg_rule {
    double eps, beta0, beta_min, q;
    double normal;     /* (1 + eps)/2                                          */
    double coulomb;    /* ((1 + q)/q) (1 + eps) mu: slope of beta* in |cot g|   */
    double cohesive;   /* ((1 + q)/q) 2 mu C: weight of the cohesion term       */
    double eta_unit;   /* q/(2(1 + q)): eta = eta_unit (1 + beta)               */
    int constant;      /* the mu = inf limit: beta = beta0 always               */
} rg_rule;

/*
 * Fold eps, mu, beta0, beta_min, cohesion and q into a rule.  Inputs must be valid.
 *
 * A finite mu so large that the Coulomb slope ((1+q)/q)(1+eps) mu overflows (mu above 9e304 to
 * 7e307, by q and eps) is the mu = inf limit: beta* = +inf for every approaching pair, so beta = beta0 always
 * (eq. betax), and the rule says so rather than carry inf (and inf * 0 = NaN for the cohesion
 * weight when C = 0).  Below the overflow the finite rule is exact and tends to that limit by
 * itself: at mu = 1e200 beta* < beta0 needs |cot gamma| < 1e-200.  A cohesion weight that
 * overflows alone (mu C huge) is +inf and gives beta* = +inf, sticking, too.
 */
static inline rg_rule rg_rule_make(double eps, double mu, double beta0, double beta_min,
                                   double cohesion, double q)
{
    rg_rule r;
    r.eps = eps;
    r.beta0 = beta0;
    r.beta_min = beta_min;
    r.q = q;
    r.normal = 0.5 * (1.0 + eps);
    double coulomb = (1.0 + q) / q * (1.0 + eps) * mu;
    r.constant = isinf(mu) || !isfinite(coulomb);
    r.coulomb = r.constant ? 0.0 : coulomb;
    r.cohesive = r.constant ? 0.0 : (1.0 + q) / q * 2.0 * mu * cohesion;
    r.eta_unit = q / (2.0 * (1.0 + q));
    return r;
}

/* The rule of a parameter set: its eps, mu, beta0, beta_min, cohesion and q. */
static inline rg_rule rg_rule_of(const rg_params *p)
{
    return rg_rule_make(p->eps, p->mu, p->beta0, p->beta_min, p->cohesion, p->q);
}

/*
 * Smooth elastic spheres: n.g' = -n.g and no tangential impulse (mu = 0, so beta = -1).  The rule
 * of the equilibration, and of the t_c rule in RG_TC_SMOOTH mode.
 */
static inline rg_rule rg_rule_smooth_elastic(double q)
{
    const double eps = 1.0, mu = 0.0, beta0 = 1.0, beta_min = -1.0, cohesion = 0.0;
    return rg_rule_make(eps, mu, beta0, beta_min, cohesion, q);
}

/*
 * Perfectly rough elastic spheres: n.g' = -n.g and n x g' = -n x g (beta = +1 always: mu = inf,
 * beta0 = 1).  The t_c rule in RG_TC_ROUGH mode.
 */
static inline rg_rule rg_rule_rough_elastic(double q)
{
    const double eps = 1.0, mu = INFINITY, beta0 = 1.0, beta_min = -1.0, cohesion = 0.0;
    return rg_rule_make(eps, mu, beta0, beta_min, cohesion, q);
}

/*
 * The tangential restitution for a contact with normal speed |n.g| = gn_abs and tangential speed
 * |g x n| = gt_abs > 0, and the branch it falls on.
 *
 * Coulomb sliding, eq. (betagamma) with |cot gamma| = |n.g|/|g x n|:
 *     beta* = -1 + ((1+q)/q) mu (1+eps) |cot gamma|
 * and with cohesion (section 4, Hertz contact time dt = a c^(-4/5) |n.g|^(-1/5), C = F0 a c^(-4/5)/m):
 *     beta* = -1 + ((1+q)/q) mu [ (1+eps) |cot gamma| + 2 C |n.g|^(-1/5) / |g x n| ].
 * Sticking for beta* >= beta0 (gamma > gamma0, eq. gamma0x), so beta = min(beta0, beta*) (eq. betax);
 * the roughness floor then gives beta = max(beta_min, min(beta0, beta*)).
 */
static inline double rg_rule_beta(const rg_rule *r, double gn_abs, double gt_abs, int *branch)
{
    if (r->constant || !(gt_abs > 0.0)) {
        *branch = RG_BRANCH_STICKING;
        return r->beta0;
    }
    double load = r->coulomb * gn_abs;
    if (r->cohesive > 0.0 && gn_abs > 0.0)
        load += r->cohesive * pow(gn_abs, -0.2);
    /* beta* >= beta0  <=>  load >= (1 + beta0) |g x n|; compared without dividing */
    if (load >= (1.0 + r->beta0) * gt_abs) {
        *branch = RG_BRANCH_STICKING;
        return r->beta0;
    }
    double beta = -1.0 + load / gt_abs;
    if (beta < r->beta_min) {
        *branch = RG_BRANCH_FLOORED;
        return r->beta_min;
    }
    *branch = RG_BRANCH_SLIDING;
    return beta;
}

/*
 * Apply the rule to spheres 1 and 2 touching along the unit vector n (from 2 to 1), eq. (Deltas):
 *     dv = -((1+eps)/2) (n.v12) n - eta g_t,         v1' = v1 + dv,  v2' = v2 - dv,
 *     dw = (2 eta/(q a)) n x g,                       w1' = w1 + dw,  w2' = w2 + dw,
 * with g = v12 + (a/2) n x (w1 + w2), g_t = g - (n.g) n and eta = q (1 + beta)/(2 (1 + q)).
 * This gives n.g' = -eps n.g and n x g' = -beta n x g (eqs. rauku4, rauku5) and conserves linear
 * momentum and angular momentum about any point.  Returns the branch; *beta_out gets beta and
 * *cos_gamma gets n.g/|g|.  Pairs that are not approaching (n.v12 >= 0) are left unchanged and
 * reported as RG_BRANCH_STICKING with cos_gamma = 0.
 */
static inline int rg_rule_apply(const rg_rule *r, const double n[3], double v1[3], double v2[3],
                                double w1[3], double w2[3], double *beta_out, double *cos_gamma)
{
    double v12[3] = {v1[0] - v2[0], v1[1] - v2[1], v1[2] - v2[2]};
    double gn = n[0] * v12[0] + n[1] * v12[1] + n[2] * v12[2];
    if (!(gn < 0.0)) {
        *beta_out = r->beta0;
        *cos_gamma = 0.0;
        return RG_BRANCH_STICKING;
    }
    double ws[3] = {0.5 * (w1[0] + w2[0]), 0.5 * (w1[1] + w2[1]), 0.5 * (w1[2] + w2[2])};
    /* g = v12 + (a/2) n x (w1 + w2); its normal part is gn because n x w is tangential */
    double g[3] = {v12[0] + n[1] * ws[2] - n[2] * ws[1],
                   v12[1] + n[2] * ws[0] - n[0] * ws[2],
                   v12[2] + n[0] * ws[1] - n[1] * ws[0]};
    double gt[3] = {g[0] - gn * n[0], g[1] - gn * n[1], g[2] - gn * n[2]};
    double gt2 = gt[0] * gt[0] + gt[1] * gt[1] + gt[2] * gt[2];
    int branch;
    double beta = rg_rule_beta(r, -gn, sqrt(gt2), &branch);
    double eta = r->eta_unit * (1.0 + beta);
    double kn = -r->normal * gn;
    double kw = 2.0 * eta / r->q;
    /* n x g = n x g_t */
    double nxg[3] = {n[1] * gt[2] - n[2] * gt[1], n[2] * gt[0] - n[0] * gt[2],
                     n[0] * gt[1] - n[1] * gt[0]};
    for (int d = 0; d < 3; d++) {
        double dv = kn * n[d] - eta * gt[d];
        double dw = kw * nxg[d];
        v1[d] += dv;
        v2[d] -= dv;
        w1[d] += dw;
        w2[d] += dw;
    }
    *beta_out = beta;
    *cos_gamma = gn / sqrt(gn * gn + gt2);
    return branch;
}

#endif /* RG_COLLIDE_H */
