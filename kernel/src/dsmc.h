/*
 * dsmc.h -- the homogeneous DSMC method (RG_METHOD_DSMC): the state it keeps on the handle and
 * the functions sim.c calls.  The algorithm is described in dsmc.c and docs/DSMC.md.
 */
#ifndef RG_DSMC_H
#define RG_DSMC_H

#include <stddef.h>
#include <stdint.h>

#include <gsl/gsl_rng.h>

/*
 * One particle: velocity, angular velocity and the time of its previous collision (the t_c
 * rule).  No position: the gas is homogeneous.  Padded to one 64-byte cache line, so that a
 * candidate pair costs two line fetches: at N = 10^6, where the loop is bound by the lines in
 * flight, unpadded 56-byte records (which mostly straddle two lines) measured 20 % slower.
 */
typedef struct rg_dsmc_particle {
    double v[3];
    double w[3];
    double t_last;
    double pad;
} rg_dsmc_particle;

_Static_assert(sizeof(rg_dsmc_particle) == 64, "a DSMC particle is one cache line");

/*
 * Candidate pairs are drawn this many candidates ahead, so that their records can be fetched
 * (about four collisions ahead; 16 measured faster than 8 or 12 at N = 10^6, no different at 10^4).
 */
#define RG_DSMC_AHEAD 16u

typedef struct rg_dsmc {
    rg_dsmc_particle *p;      /* N records                                                    */
    uint64_t rng[4];          /* xoshiro256+ state, seeded from the handle's GSL generator     */
    double rate_unit;         /* candidate rate per unit relative-speed bound: 3 N phi g(a)    */
    double smax2;             /* bound on max_i |v_i|^2 (valid at every moment)                */
    double gmaj2;             /* (2 sqrt(smax2))^2, the bound on |v_i - v_j|^2 of any pair      */
    double lambda;            /* candidate rate: rate_unit * 2 sqrt(smax2)                     */
    uint64_t refresh_every;   /* accepted collisions between exact recomputations of smax2     */
    uint64_t until_refresh;
    double t_base;            /* time of the last accepted collision (or of the start)         */
    double chain_log;         /* -log of the flushed part of the chain's product of uniforms   */
    double chain_prod;        /* product of the waiting-time uniforms since the last flush      */
    int pending;              /* a drawn, accepted collision not yet applied                   */
    uint32_t pend_i, pend_j;
    double t_pending;
    uint32_t ahead_i[RG_DSMC_AHEAD], ahead_j[RG_DSMC_AHEAD];
    uint32_t ahead_pos;
} rg_dsmc;

struct rg_sim;

/* Heap bytes of the DSMC state for n particles (records and the state above). */
size_t rg_dsmc_bytes(uint32_t n);

/* Allocate the DSMC state of sim->n particles on sim->dsmc.  RG_OK or RG_ERR_NOMEM. */
int rg_dsmc_create(struct rg_sim *sim);

/*
 * The initial state: Maxwell-Boltzmann velocities drawn from rng (zero momentum, T_tr = 1
 * exactly), zero angular velocities, no previous collisions; then the fast generator is seeded
 * from rng and the first candidate pairs are drawn.
 */
void rg_dsmc_init_state(struct rg_sim *sim, gsl_rng *rng);

/* Release the DSMC state; NULL-safe. */
void rg_dsmc_free(rg_dsmc *d);

/* The collision rate constant and the majorant, computed from the velocities (at tau = 0). */
void rg_dsmc_start(struct rg_sim *sim);

/*
 * Apply every collision at or before t_stop (simulation time), or stop before the candidate or
 * the collision that would exceed max_events or max_collisions (0 = no limit).  Same contract as
 * rg_engine_run; the events are the candidate pairs.
 */
int rg_dsmc_run(struct rg_sim *sim, double t_stop, uint64_t max_events, uint64_t max_collisions,
                int *stop);

#endif /* RG_DSMC_H */
