/**
 * @file    ecu.h
 * @brief   The periodic ECU task: inputs -> eq. 6 model -> observer estimate -> controller
 *          -> observer propagation with the applied u -> outputs.
 *
 * Same order as ecu_emulator/ecu_algorithm.py (MilEcu.step).  A configuration of another
 * layout version (aseha_config_t.version != ASEHA_CONFIG_VERSION) puts the task in mode
 * FAULT: u = 0 and nothing is computed.  The observer law (PABESO,
 * SESO, VBESO) and the controller variant (DBLF-CFBC, FBLF, ABLF) are configuration.
 *
 * Inputs are what the CAN decode delivers, as exact integers (no conversion loss there):
 * x_L in nm (PlantSensors raw * 200), P_p and P_r in Pa (raw * 400), the reference in fixed
 * point, and the tick (sample index, t = tick T).  Range checks: |x_L| > x_max_nm (0.1 m) and
 * pressures outside [0, p_max_pa] (25 MPa) are saturated to the range and flagged
 * (ASEHA_F_*_RANGE, mode DEGRADED); nothing wraps.
 *
 * <b>Scaling and overflow behaviour:</b>
 *   x_L nm (int32) -> Q31 m by the constant 2^31/1e9 in Q29: error <= 0.58 LSB of Q31
 *   (0.27 nm); x_d Q31 m, x_d' Q29 m/s, x_d'' Q22 m/s^2, x_d''' Q20 m/s^3 (DBLF-CFBC uses
 *   x_d and x_d'; the other two are accepted for the interface); u out in nA (Q0), the value
 *   ValveCommand.u carries.  Status: k, xi1 Q31 m; z Q31/Q29/Q22/Q20; w Q23 rad/s;
 *   P_L Q4 Pa; gamma Q38 (m/s^3)/nA.  See pabeso.h, dblf_cfbc.h, aseha_model.h.
 */
#ifndef ECU_H
#define ECU_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"
#include "dblf_cfbc.h"
#include "pabeso.h"

/** Operating modes (EcuStatus1.mode). */
#define ECU_MODE_INIT     ((uint32_t)0U)
#define ECU_MODE_RUN      ((uint32_t)1U)
#define ECU_MODE_DEGRADED ((uint32_t)2U)
#define ECU_MODE_FAULT    ((uint32_t)3U) /**< configuration version mismatch: u = 0 */

/** Inputs of one tick. */
typedef struct
{
    int32_t x_L_nm; /**< Q0 nm    measured position */
    int32_t p_p_pa; /**< Q0 Pa    cap-side pressure (absolute) */
    int32_t p_r_pa; /**< Q0 Pa    rod-side pressure (absolute) */
    int32_t x_d;    /**< Q31 m    reference */
    int32_t v_d;    /**< Q29 m/s  */
    int32_t a_d;    /**< Q22 m/s^2 (not used by DBLF-CFBC) */
    int32_t j_d;    /**< Q20 m/s^3 (not used by DBLF-CFBC) */
    uint32_t tick;  /**< sample index */
} ecu_in_t;

/** Outputs of one tick. */
typedef struct
{
    int32_t u_nA;     /**< Q0 nA    valve command */
    int32_t u_raw_nA; /**< Q0 nA    before the current limit */
    int32_t k;        /**< Q31 m    barrier */
    int32_t xi1;      /**< Q31 m    tracking error */
    int32_t z[4];     /**< Q31, Q29, Q22, Q20: estimate used this tick */
    int32_t w;        /**< Q23 rad/s bandwidth (w_opt) */
    int32_t w_d;      /**< Q23 rad/s desired bandwidth */
    int32_t P_L;      /**< Q4 Pa    load pressure */
    int32_t gamma;    /**< Q38 (m/s^3)/nA used this tick */
    uint32_t mode;    /**< ECU_MODE_* */
    uint32_t flags;   /**< ASEHA_F_* */
} ecu_out_t;

/** ECU task instance (caller-owned, no heap). */
typedef struct
{
    const aseha_config_t *cfg;
    aseha_model_t model;
    pabeso_t obs;
    dblf_cfbc_t ctl;
    aseha_terms_t terms; /**< model terms of the last tick */
    pabeso_est_t est;    /**< observer estimate of the last tick */
    dblf_out_t ctl_out;  /**< controller signals of the last tick */
    uint32_t mode;
    uint32_t cfg_ok; /**< cfg->version == ASEHA_CONFIG_VERSION (else mode FAULT) */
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
 * @brief  Restart model, observer and controller from an initial estimate.
 * @param[in,out] e   instance.
 * @param[in]     z0  estimate in the observer state formats (Q31 m, Q29 m/s, Q22 m/s^2,
 *                    Q20 m/s^3).
 *
 * <b>Scaling and overflow behaviour:</b> none; mode INIT (or FAULT for a bad config).
 */
void ecu_reset(ecu_t *e, const int32_t z0[4]);

/**
 * @brief  One period of the task: range checks, model, estimate, control, propagation.
 * @param[in,out] e    instance.
 * @param[in]     in   inputs (formats of ecu_in_t: x_L nm, pressures Pa, references).
 * @param[out]    out  outputs (formats of ecu_out_t: u nA, internal signals, mode, flags).
 *
 * <b>Scaling and overflow behaviour:</b> inputs outside their range are saturated and
 * flagged (ASEHA_F_*_RANGE, mode DEGRADED); every internal signal saturates to its format
 * (ASEHA_F_OBS_SAT / ASEHA_F_CTL_SAT), never wraps; u is limited to u_max.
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
 *                   6 pabeso_est_t, 7 dblf_cfbc_t, 8 dblf_out_t, 9 dblf_in_t.
 * @return the size in bytes; 0 for any other value.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
uint32_t ecu_abi_size(uint32_t which);

#endif /* ECU_H */
