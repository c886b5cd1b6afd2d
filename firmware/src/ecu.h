/**
 * @file    ecu.h
 * @brief   The periodic, delay-aware ECU task: command history with echoed actuation
 *          delays -> observers advanced to the slot with the applied input -> estimate of the
 *          slot (or a bridge) -> mode machine -> prediction across the horizon -> controller
 *          -> the command appended to the history.
 *
 * Operation for operation the float reference ecu_emulator/ecu/mil/task.py (MilEcu.task):
 *   1. echo: the sample's echo measures the delay of the command it names, the others are
 *      re-predicted (ecu_timing.h);
 *   2. time update: from the last release's slot to this one, one period at a time, PABESO
 *      (pabeso_advance) and the fast estimator (fast_est_step) with T b_avg of the commands
 *      applied in that period (ecu_timing_hb), the innovation on the first period only;
 *   3. the sample (model terms, PABESO's estimate, eps = y - x_fast) or, without one, the
 *      bridge (innovations 0, terms and bandwidth kept);
 *   4. the mode machine (firmware/README.md, "Mode machine");
 *   5. horizon H = dhat(k, r_us) (0 with compensation off).  H = 0: the controller acts on
 *      PABESO's z and the measured x_L (z1 if bridged) at s_k, the paper's algorithm (bit for
 *      bit the task without delay compensation).  H > 0: the fast estimator's state is
 *      predicted to s_k + H in ceil(H/T) RK4 sub-steps with the commands already sent, the
 *      reference extrapolated (Taylor), the barrier decay taken at s_k + H;
 *   6. FAULT: u = u_safe, the controller does not run; the first release in RUN after
 *      FAULT restarts the controller and the barrier (k0' = max(k0, 2 |xi1|), decay from
 *      this slot);
 *   7. the command is appended to the history with its predicted delay H.
 * A configuration of another layout version (aseha_config_t.version != ASEHA_CONFIG_VERSION)
 * puts the task in mode FAULT: u = 0 and nothing is computed.
 *
 * Inputs are what the CAN decode delivers, as exact integers: x_L in nm, P_p and P_r in Pa,
 * the reference in fixed point, the slot k and the release time r_us (ECU clock, wraps),
 * the echo (slot of the command in effect at s_k, its age in us).  A sample with
 * |x_L| > x_max_nm (0.1 m) or a pressure outside [0, p_max_pa] (25 MPa) is not used: the
 * slot is bridged and the range flagged (ASEHA_F_*_RANGE).
 *
 * <b>Scaling and overflow behaviour:</b>
 *   x_L nm (int32) -> Q31 m by the constant 2^31/1e9 in Q29: error <= 0.58 LSB of Q31
 *   (0.27 nm); the reference x_d Q31 m, its derivatives Q29 m/s, Q22 m/s^2, Q20 m/s^3 (the
 *   prediction extrapolates x_d and x_d' with all four); u out in nA (Q0), the value
 *   ValveCommand.u carries.  Times and delays Q0 us; the horizon in seconds Q36
 *   (H < 31.25 ms), sub-step lengths Q39 s (< T).  Status: k, xi1 Q31 m;
 *   z Q31/Q29/Q22/Q20; w Q23 rad/s; P_L Q4 Pa; gamma Q38 (m/s^3)/nA.  See pabeso.h,
 *   dblf_cfbc.h, aseha_model.h, ecu_timing.h, fast_est.h.
 */
#ifndef ECU_H
#define ECU_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"
#include "dblf_cfbc.h"
#include "ecu_timing.h"
#include "fast_est.h"
#include "pabeso.h"

/** Operating modes (EcuStatus1.mode). */
#define ECU_MODE_INIT     ((uint32_t)0U)
#define ECU_MODE_RUN      ((uint32_t)1U)
#define ECU_MODE_DEGRADED ((uint32_t)2U)
#define ECU_MODE_FAULT    ((uint32_t)3U) /**< u = u_safe (configuration mismatch: u = 0) */

/** Largest number of periods the time update advances in one release (a longer gap
 *  advances the last ECU_GAP_MAX periods only and sets ASEHA_F_SLOT_GAP). */
#define ECU_GAP_MAX 32U

/** Inputs of one release. */
typedef struct
{
    int32_t x_L_nm;          /**< Q0 nm    measured position */
    int32_t p_p_pa;          /**< Q0 Pa    cap-side pressure (absolute) */
    int32_t p_r_pa;          /**< Q0 Pa    rod-side pressure (absolute) */
    int32_t x_d;             /**< Q31 m    reference at s_k */
    int32_t v_d;             /**< Q29 m/s  */
    int32_t a_d;             /**< Q22 m/s^2 (the prediction's extrapolation) */
    int32_t j_d;             /**< Q20 m/s^3 (the prediction's extrapolation) */
    uint32_t k;              /**< slot of this release (s_k = k T), modular */
    uint32_t r_us;           /**< Q0 us    release time on the ECU's clock (differences only) */
    uint32_t have_sample;    /**< 0: the slot is bridged (x_L, p_p, p_r ignored) */
    uint32_t echo_valid;     /**< 1: echo_src names the command in effect at s_k */
    uint32_t echo_src;       /**< slot that command was computed for */
    uint32_t echo_age_valid; /**< 1: echo_age_us is known */
    uint32_t echo_age_us;    /**< Q0 us    how long it had been in effect at s_k */
} ecu_in_t;

/** Outputs of one release. */
typedef struct
{
    int32_t u_nA;        /**< Q0 nA    valve command */
    int32_t u_raw_nA;    /**< Q0 nA    before the current limit */
    int32_t k;           /**< Q31 m    barrier (0 in FAULT) */
    int32_t xi1;         /**< Q31 m    tracking error at s_k + H (measured or predicted) */
    int32_t z[4];        /**< Q31, Q29, Q22, Q20: PABESO's estimate at s_k */
    int32_t w;           /**< Q23 rad/s bandwidth (w_opt) */
    int32_t w_d;         /**< Q23 rad/s desired bandwidth */
    int32_t P_L;         /**< Q4 Pa    load pressure */
    int32_t gamma;       /**< Q38 (m/s^3)/nA used this release (0 in FAULT) */
    uint32_t mode;       /**< ECU_MODE_* of the mode machine */
    uint32_t horizon_us; /**< Q0 us    predicted sampling-to-actuation delay H of u */
    uint32_t flags;      /**< ASEHA_F_* */
} ecu_out_t;

/** ECU task instance (caller-owned, no heap). */
typedef struct
{
    const aseha_config_t *cfg;
    aseha_model_t model;
    pabeso_t obs;
    dblf_cfbc_t ctl;
    ecu_timing_t tim;    /**< command history */
    fast_est_t fe;       /**< delay compensator's estimator (x, v, a at the last slot) */
    aseha_terms_t terms; /**< model terms of the last sample (kept on bridged slots) */
    pabeso_est_t est;    /**< PABESO's estimate of the last release */
    dblf_out_t ctl_out;  /**< controller signals of the last release that ran it */
    int32_t eps;         /**< Q31 m  y - x_fast of the last release (0: bridged) */
    uint32_t k_last;     /**< slot of the last release */
    uint32_t have_k;     /**< 1 after the first release that ran */
    uint32_t have_terms; /**< 1 after the first sample */
    uint32_t mode;       /**< ECU_MODE_* */
    uint32_t misses;     /**< consecutive bridged slots (saturates at UINT32_MAX) */
    uint32_t good;       /**< consecutive samples (saturates at UINT32_MAX) */
    uint32_t restart;    /**< 1: restart controller and barrier at the next RUN release */
    uint32_t cfg_ok;     /**< cfg->version == ASEHA_CONFIG_VERSION (else mode FAULT) */
} ecu_t;

/**
 * @brief  Bind the task to a configuration and reset it (z0 = 0).
 * @param[out] e    instance (caller-owned).
 * @param[in]  cfg  configuration (kept by reference; must outlive e).  A cfg->version other
 *                  than ASEHA_CONFIG_VERSION puts the task in ECU_MODE_FAULT (u = 0).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void ecu_init(ecu_t *e, const aseha_config_t *cfg);

/**
 * @brief  Restart model, observer, fast estimator, controller, history and mode machine.
 * @param[in,out] e   instance.
 * @param[in]     z0  estimate in the observer state formats (Q31 m, Q29 m/s, Q22 m/s^2,
 *                    Q20 m/s^3); the fast estimator starts at (z0[0], z0[1], z0[2]).
 *
 * <b>Scaling and overflow behaviour:</b> none; mode INIT (or FAULT for a bad config).
 */
void ecu_reset(ecu_t *e, const int32_t z0[4]);

/**
 * @brief  One release of the task (file comment, steps 1-7).
 * @param[in,out] e    instance.
 * @param[in]     in   inputs (formats of ecu_in_t).
 * @param[out]    out  outputs (formats of ecu_out_t: u nA, internal signals, mode, H, flags).
 *                     Before the first usable sample: u = u_safe, mode INIT, nothing else
 *                     computed.
 *
 * <b>Scaling and overflow behaviour:</b> a sample outside its range is bridged and flagged
 * (ASEHA_F_*_RANGE); every internal signal saturates to its format (ASEHA_F_OBS_SAT /
 * ASEHA_F_CTL_SAT), never wraps; u is limited to u_max; H to h_max_us (ASEHA_F_H_MAX); the
 * time update to ECU_GAP_MAX periods (ASEHA_F_SLOT_GAP).
 */
void ecu_step(ecu_t *e, const ecu_in_t *in, ecu_out_t *out);

/**
 * @brief  The ECU's input conversion nm -> Q31 m, exposed for the tests.
 * @param[in] x_nm  position in nm (Q0), any int32.
 * @return round(x_nm 2^31 / 1e9) in Q31 m, saturated to int32.
 *
 * <b>Scaling and overflow behaviour:</b> Q0 x Q29 constant (2^31/1e9) -> Q31, rounded once
 * (ties up), saturated (|x| >= 1 m).
 */
int32_t ecu_x_nm_to_q31(int32_t x_nm);

/**
 * @brief  sizeof of the public structs, for the SIL's ABI check.
 * @param[in] which  0 config, 1 ecu_t, 2 ecu_in_t, 3 ecu_out_t, 4 aseha_terms_t, 5 pabeso_t,
 *                   6 pabeso_est_t, 7 dblf_cfbc_t, 8 dblf_out_t, 9 dblf_in_t,
 *                   10 ecu_timing_t, 11 ecu_segments_t, 12 fast_est_t.
 * @return the size in bytes; 0 for any other value.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
uint32_t ecu_abi_size(uint32_t which);

#endif /* ECU_H */
