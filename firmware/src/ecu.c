/**
 * @file    ecu.c
 * @brief   The ECU task (see ecu.h).
 */
#include "ecu.h"

#include <string.h>

#include "fixmath.h"

/* 2^31 / 1e9 in Q29: round(2.147483648 * 2^29). */
#define ECU_NM_TO_Q31_Q29 ((int32_t)1152921505)

/* |x_nm| <= 2^31: |product| < 2^62; Q0 x Q29 -> Q31 (>> 29), saturated */
static int32_t ecu_nm_to_q31(int32_t x_nm)
{
    return fx_sat32(fx_mul_rs(x_nm, ECU_NM_TO_Q31_Q29, 29U));
}

int32_t ecu_x_nm_to_q31(int32_t x_nm)
{
    return ecu_nm_to_q31(x_nm);
}

static void ecu_do_reset(ecu_t *e, const int32_t z0[4])
{
    aseha_model_reset(&e->model);
    pabeso_reset(&e->obs, z0);
    dblf_cfbc_reset(&e->ctl);
    e->mode = (e->cfg_ok != 0U) ? ECU_MODE_INIT : ECU_MODE_FAULT;
}

void ecu_init(ecu_t *e, const aseha_config_t *cfg)
{
    const int32_t z0[4] = {0, 0, 0, 0};
    e->cfg = cfg;
    if (cfg->version == ASEHA_CONFIG_VERSION)
    {
        e->cfg_ok = 1U;
    }
    else
    {
        e->cfg_ok = 0U;
    }
    aseha_model_init(&e->model, &cfg->model);
    pabeso_init(&e->obs, &cfg->obs);
    dblf_cfbc_init(&e->ctl, &cfg->ctl);
    ecu_do_reset(e, z0);
}

void ecu_reset(ecu_t *e, const int32_t z0[4])
{
    ecu_do_reset(e, z0);
}

/* Clamp v to [lo, hi]; flags bit when clamped. */
static int32_t ecu_range(int32_t v, int32_t lo, int32_t hi, uint32_t *fl, uint32_t bit)
{
    const int32_t r = fx_clamp32(v, lo, hi);
    if (r != v)
    {
        *fl |= bit;
    }
    return r;
}

/* The task proper (configuration checked). */
static void ecu_run(ecu_t *e, int32_t x, int32_t p_p, int32_t p_r, const ecu_in_t *in,
                    uint32_t fl_in, ecu_out_t *out)
{
    uint32_t fl = fl_in;
    dblf_in_t ci;
    uint32_t i;
    aseha_model_base(&e->model, x, p_p, p_r, &e->terms);
    pabeso_estimate(&e->obs, x, p_p, p_r, &e->est);
    ci.tick = in->tick;
    ci.x = x;
    ci.x_d = in->x_d;
    ci.v_d = in->v_d;
    dblf_cfbc_step(&e->ctl, &ci, &e->est, &e->model, &e->terms, &e->ctl_out);
    pabeso_propagate(&e->obs, &e->terms, e->ctl_out.gamma, e->ctl_out.u_nA);
    fl |= e->est.flags | e->ctl_out.flags | e->obs.flags;

    if ((fl & (ASEHA_F_XL_RANGE | ASEHA_F_PP_RANGE | ASEHA_F_PR_RANGE)) != 0U)
    {
        e->mode = ECU_MODE_DEGRADED;
    }
    else
    {
        e->mode = ECU_MODE_RUN;
    }
    out->u_nA = e->ctl_out.u_nA;
    out->u_raw_nA = e->ctl_out.u_raw_nA;
    out->k = e->ctl_out.k;
    out->xi1 = e->ctl_out.xi1;
    for (i = 0U; i < 4U; i++)
    {
        out->z[i] = e->est.z[i];
    }
    out->w = e->est.w;
    out->w_d = e->est.w_d;
    out->P_L = e->est.P_L;
    out->gamma = e->ctl_out.gamma;
    out->mode = e->mode;
    out->flags = fl;
}

void ecu_step(ecu_t *e, const ecu_in_t *in, ecu_out_t *out)
{
    const aseha_config_t *cfg = e->cfg;
    uint32_t fl = 0U;
    const int32_t x_nm = ecu_range(in->x_L_nm, -cfg->x_max_nm, cfg->x_max_nm, &fl,
                                   ASEHA_F_XL_RANGE);
    const int32_t p_p = ecu_range(in->p_p_pa, 0, cfg->p_max_pa, &fl, ASEHA_F_PP_RANGE);
    const int32_t p_r = ecu_range(in->p_r_pa, 0, cfg->p_max_pa, &fl, ASEHA_F_PR_RANGE);
    const int32_t x = ecu_nm_to_q31(x_nm);
    if (e->cfg_ok == 0U)
    {
        /* wrong configuration layout: command nothing */
        (void)memset(out, 0, sizeof(*out));
        out->mode = ECU_MODE_FAULT;
        out->flags = fl;
    }
    else
    {
        ecu_run(e, x, p_p, p_r, in, fl, out);
    }
}

uint32_t ecu_abi_size(uint32_t which)
{
    static const uint32_t sizes[10] = {
        (uint32_t)sizeof(aseha_config_t), (uint32_t)sizeof(ecu_t),
        (uint32_t)sizeof(ecu_in_t),       (uint32_t)sizeof(ecu_out_t),
        (uint32_t)sizeof(aseha_terms_t),  (uint32_t)sizeof(pabeso_t),
        (uint32_t)sizeof(pabeso_est_t),   (uint32_t)sizeof(dblf_cfbc_t),
        (uint32_t)sizeof(dblf_out_t),     (uint32_t)sizeof(dblf_in_t)};
    return (which < 10U) ? sizes[which] : 0U;
}
