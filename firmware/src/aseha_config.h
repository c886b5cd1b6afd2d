/**
 * @file    aseha_config.h
 * @brief   Configuration of the ECU task: every gain, limit and precomputed coefficient.
 *
 * One caller-owned, read-only struct per parameter set.  The default set
 * (aseha_config_default, in the generated file aseha_config_default.c) is produced from the
 * Python ``DEFAULT`` ParamSet by tools/gen_fw_config.py with the conversion code of
 * ecu_emulator/fw_config.py, which is also what the SIL builds other sets with at run time,
 * so Python and C cannot drift.  The generator checks that every value fits its Q format
 * (and refuses a parameter set that does not).
 *
 * Units: SI, except the ECU I/O: position in nm, pressure in Pa, current in nA (integers,
 * exactly what the CAN signals carry: x_L raw * 200 nm, P raw * 400 Pa, u raw nA).
 * The Q format of every field is written beside it; "Q31 m" means raw = value[m] * 2^31.
 */
#ifndef ASEHA_CONFIG_H
#define ASEHA_CONFIG_H

#include <stdint.h>

/** Bandwidth laws of the observer (section 5.1: only the bandwidth law differs). */
#define ASEHA_LAW_PABESO 0U
#define ASEHA_LAW_SESO   1U
#define ASEHA_LAW_VBESO  2U

/** Eq. 6 model terms (nominal plant, Remark-2 leakage). */
typedef struct
{
    int32_t L_p;   /**< Q31 m      V_p0 / A_p: 1/V_p = (1/A_p) / (L_p + x)            */
    int32_t L_r;   /**< Q31 m      V_r0 / A_r: 1/V_r = (1/A_r) / (L_r - x)            */
    int32_t c_ap;  /**< Q19 m/s^2  (beta_e/m) A_p + (B/m) cl0  (alpha_h = -c_ap/(L_p+x) -
                      c_ar/(L_r-x)) */
    int32_t c_ar;  /**< Q19 m/s^2  (beta_e/m) A_r + (B/m) cl0                         */
    int32_t b_m;   /**< Q25 1/s    B / m                                               */
    int32_t cl0;   /**< Q30 m/s    2 beta_e c_ip / (A_p + A_r): cl = cl0 (1/(L_p+x) + 1/(L_r-x)) */
    int32_t clg;   /**< Q26 m^2/s^3 cl0 * g                                            */
    int32_t bmcep; /**< Q48 1/(Pa s^3) (beta_e/m) c_ep, times A_r/V_r * P_r [m/s^3]   */
    int32_t gq;    /**< Q54 (m^2/s^3)/(nA sqrt(Pa))  (beta_e/m) k_t k_sv * 1e-9         */
    int32_t P_s;   /**< Q0 Pa      supply pressure                                     */
    int32_t P_0;   /**< Q0 Pa      return pressure                                     */
} aseha_model_cfg_t;

/** Observer (eq. 10, RK4 step with the innovation held) and its bandwidth laws (eqs. 7-9). */
typedef struct
{
    uint32_t law;     /**< ASEHA_LAW_PABESO | _SESO | _VBESO                              */
    int32_t h;        /**< Q39 s      sample period T                                      */
    int32_t l[4];     /**< Q28        l1..l4 of K(w) = [l1 w, l2 w^2, l3 w^3, l4 w^4]      */
    uint32_t q_w[4];  /**< Q formats of w^i (int32), chosen from w_max: w_max^i < 2^(30 - q); q_w[0]
                         = 23 */
    uint32_t q_g[4];  /**< Q formats of G_i = l_i w^i (int32), chosen likewise                */
    uint32_t q_hg[4]; /**< Q formats of T G_i (int32), chosen likewise                       */
    int32_t w_min;    /**< Q23 rad/s                                                       */
    int32_t w_max;    /**< Q23 rad/s  (< 256)                                              */
    int32_t w_span;   /**< Q23 rad/s  w_max - w_min                                        */
    /* PABESO, eqs. 7-8 */
    int32_t A_ratio;  /**< Q31        A_r / A_p (P_L = P_p - P_r A_r/A_p)                  */
    int32_t P_nom;    /**< Q4 Pa                                                           */
    int32_t delta_P;  /**< Q4 Pa      deadzone                                             */
    int32_t eta_pmax; /**< Q48 1/Pa   eta / P_max                                          */
    int32_t s_decay;  /**< Q31        exp(-T / tau) - 1 (negative; increment form)         */
    int32_t s_gain;   /**< Q31        (1 - exp(-T/tau)) (1 - K_f)                          */
    int32_t K_f;      /**< Q31                                                             */
    int32_t K_f1;     /**< Q31        1 - K_f (start value s0 = (1 - K_f) w_d)             */
    /* SESO */
    int32_t seso_eps; /**< Q31 m                                                           */
    int32_t seso_w;   /**< Q23 rad/s  min(h w_min, w_max)                                  */
    /* VBESO */
    int32_t vb_delta; /**< Q31 m                                                           */
    int32_t vb_k;     /**< Q16 1/m                                                         */
    int32_t vb_gain;  /**< Q23 rad/s  (w_max - w_min) 2/pi                                 */
} aseha_obs_cfg_t;

/** Exact discretization (predictive first-order hold) of one second-order command filter
 *  x = (chi1, chi2 = chi1'):  x+ = P x + G0 a_k + G1 (a_k - a_{k-1}).
 *  Formats by dimension: P00, P11, G00, G10 dimensionless (|.| <= 2), P01 in s (|.| <= 2^-8),
 *  P10, G01, G11 in 1/s (|.| <= 2048). */
typedef struct
{
    int32_t P00; /**< Q28        */
    int32_t P01; /**< Q38 s      */
    int32_t P10; /**< Q18 1/s    */
    int32_t P11; /**< Q28        */
    int32_t G00; /**< Q28        */
    int32_t G01; /**< Q18 1/s    */
    int32_t G10; /**< Q28        */
    int32_t G11; /**< Q18 1/s    */
} aseha_filt_cfg_t;

/** Exact discretization of one first-order compensator v' = -rho v + in:
 *  v+ = v + (a - 1) v + b0 in_k + b1 (in_k - in_{k-1}). */
typedef struct
{
    int32_t rho; /**< Q24 1/s                                                         */
    int32_t am1; /**< Q34        exp(-rho T) - 1 (negative, rho T < 0.12)             */
    int32_t b0;  /**< Q39 s                                                           */
    int32_t b1;  /**< Q39 s                                                           */
} aseha_comp_cfg_t;

/** DBLF-CFBC (eqs. 11-27); FBLF and ABLF as flags. */
typedef struct
{
    uint32_t adaptive;   /**< 1: k(t) of eq. 12 (DBLF-CFBC, ABLF); 0: k = k_fixed (FBLF)  */
    uint32_t use_dphy;   /**< 1: d_phy in eq. 27 (DBLF-CFBC, FBLF); 0: ABLF               */
    int32_t K1p;         /**< Q20 1/s    2 K1 / pi                                        */
    int32_t K2;          /**< Q20 1/s                                                      */
    int32_t K3;          /**< Q20 1/s                                                      */
    int32_t k0;          /**< Q31 m                                                        */
    int32_t lambda_c;    /**< Q26 1/s                                                      */
    int32_t k_decay;     /**< Q34        exp(-lambda_c T) - 1 (increment form, > -0.125)  */
    int32_t lambda_T;    /**< Q36        lambda_c T (re-synchronisation after a tick gap)  */
    int32_t mu_c;        /**< Q42 m/(m/s^3)                                                */
    int32_t k_inf;       /**< Q31 m                                                        */
    int32_t k_fixed;     /**< Q31 m                                                        */
    int32_t k_min;       /**< Q31 m      lower guard of k: 2^-10 m (1/k in Q20 stays < 2^30)  */
    int32_t theta_max;   /**< Q29 rad    (<= 1.5)                                          */
    int32_t u_max_nA;    /**< Q0 nA                                                        */
    aseha_filt_cfg_t f1; /**< command filter of alpha1: chi1 Q29 m/s, chi2 Q22 m/s^2       */
    aseha_filt_cfg_t f2; /**< command filter of alpha2: chi1 Q22 m/s^2, chi2 Q16 m/s^3     */
    aseha_comp_cfg_t c1; /**< compensator v1 (Q29)                                         */
    aseha_comp_cfg_t c2; /**< compensator v2 (Q22)                                         */
} aseha_ctl_cfg_t;

/** Timing of the task: delay compensation (ecu_timing, fast_est) and the mode machine. */
typedef struct
{
    uint32_t delay_comp; /**< 1: predict across the measured delay; 0: the paper's task (H = 0) */
    int32_t T_us;        /**< Q0 us      sample period (slot length), 1..3900                 */
    int32_t d0_us;       /**< Q0 us      delay assumed until an echo has measured one (>= 0)  */
    int32_t h_max_us;    /**< Q0 us      largest horizon H (firmware guard: 16 T)             */
    uint32_t n_fault;    /**< missed slots (bridged, DEGRADED) before FAULT, >= 1             */
    uint32_t m_recover;  /**< consecutive samples in FAULT before RUN again, >= 1            */
    int32_t u_safe_nA;   /**< Q0 nA      valve command in FAULT (and before the first sample) */
    int32_t fe_3p;       /**< Q19 1/s    3 p      (p: triple error pole of the fast estimator) */
    int32_t fe_3p2;      /**< Q10 1/s^2  3 p^2                                                */
    int32_t fe_p3;       /**< Q2 1/s^3   p^3                                                  */
} aseha_timing_cfg_t;

/** Everything the ECU task needs. */
typedef struct
{
    uint32_t version; /**< ASEHA_CONFIG_VERSION                                       */
    int32_t x_max_nm; /**< Q0 nm      accepted |x_L| (0.1 m = 100000000 nm)            */
    int32_t p_max_pa; /**< Q0 Pa      accepted pressure range [0, p_max] (25 MPa)      */
    aseha_model_cfg_t model;
    aseha_obs_cfg_t obs;
    aseha_ctl_cfg_t ctl;
    aseha_timing_cfg_t tim;
} aseha_config_t;

/** Status flags (bitfield of the ECU output, OR of what happened this tick). */
#define ASEHA_F_XL_RANGE   0x0001U /**< |x_L| > x_max: saturated to +-x_max               */
#define ASEHA_F_PP_RANGE   0x0002U /**< P_p outside [0, p_max]: saturated                  */
#define ASEHA_F_PR_RANGE   0x0004U /**< P_r outside [0, p_max]: saturated                  */
#define ASEHA_F_BARRIER    0x0008U /**< theta clamped at theta_max (|xi1| close to k)       */
#define ASEHA_F_U_SAT      0x0010U /**< current limit u_max active                          */
#define ASEHA_F_GAMMA_ZERO 0x0020U /**< gamma_u of sign(num) <= 0: u = 0                    */
#define ASEHA_F_CTL_SAT    0x0040U /**< a controller signal saturated to its Q range        */
#define ASEHA_F_OBS_SAT    0x0080U /**< an observer state or signal saturated               */
#define ASEHA_F_K_MIN      0x0100U /**< k below k_min: clamped                              */
#define ASEHA_F_TICK_GAP   0x0200U /**< tick not consecutive: exp(-lambda_c t) recomputed   */
#define ASEHA_F_BRIDGED    0x0400U /**< no usable sample for this slot: bridged             */
#define ASEHA_F_SLOT_GAP   0x0800U /**< more than ECU_GAP_MAX slots since the last release  */
#define ASEHA_F_H_MAX      0x1000U /**< predicted horizon above h_max_us: clamped           */
#define ASEHA_F_RESTART    0x2000U /**< FAULT -> RUN: controller and barrier restarted      */

/** Layout version of aseha_config_t (bumped with every change of the struct). */
#define ASEHA_CONFIG_VERSION 2U

/** The default parameter set (generated: aseha_config_default.c). */
extern const aseha_config_t aseha_config_default;

#endif /* ASEHA_CONFIG_H */
