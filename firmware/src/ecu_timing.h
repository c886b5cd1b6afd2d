/**
 * @file    ecu_timing.h
 * @brief   The ECU's knowledge of its own commands in time: a ring of the last ECU_RING valve
 *          commands with their measured or predicted actuation delays, the delay prediction,
 *          and the applied input over an interval (fixed-point port of
 *          ecu_emulator/ecu/mil/timing.py, CommandHistory, and MilEcu._b).
 *
 * Time base: the plant's sample slots k (uint32, s_k = k T).  Every delay is a duration in
 * integer microseconds relative to a slot; the ECU's release times r_us (its own free-running
 * uint32 clock) appear only as differences of two of them, taken modulo 2^32 (valid while two
 * releases are less than 2^31 us = 35 min apart).  Slot differences are taken modulo 2^32 too.
 *
 *   echo:    the sample of slot k says command src was in effect, applied age us before s_k:
 *            d_src = (k - src) T - age (measured); every command not measured is re-predicted,
 *            d_c = dhat(src_c, r_c), and one newer than the echoed command is not applied yet:
 *            d_c = max(d_c, (k - src_c) T + 1).
 *   dhat(src, r) = d_m + (r - r_m) - (src - src_m) T, clamped >= 0, m the newest measured
 *            command (none: d0; compensation off: 0).
 *   apply times p_c = (src_c - k) T + d_c relative to s_k, made non-decreasing (FIFO); before
 *            the first command its value is taken.
 *   input:   h b_avg(t0, t1) = sum_i (n_i / (t1 - t0)) h gamma(u_i) u_i + h d_phy over the
 *            pieces (n_i us, u_i) of the applied command on [t0, t1] (us relative to s_k), with
 *            gamma = gamma_pos (u >= 0) / gamma_neg of the given model terms.
 *
 * <b>Scaling and overflow behaviour:</b> delays and times are Q0 us, int32 stored, formed in
 * int64 and saturated to int32 (never wrap); u Q0 nA; h Q39 s; h gamma Q46 (rounded, as in
 * pabeso_propagate()); h b in Q38 m/s^2 (int64): one rounding per piece (0.5 LSB of Q38) and
 * none for a single piece (then bit for bit the term pabeso_propagate() forms).
 */
#ifndef ECU_TIMING_H
#define ECU_TIMING_H

#include <stdint.h>

#include "aseha_config.h"
#include "aseha_model.h"

/** Commands remembered (the MIL's timing.RING). */
#define ECU_RING 16U
/** Largest number of pieces of the applied command over one interval (ECU_RING + 1). */
#define ECU_SEG_MAX 17U

/** One valve command sent. */
typedef struct
{
    uint32_t src;      /**< slot it was computed for */
    int32_t u_nA;      /**< Q0 nA    value */
    uint32_t r_us;     /**< Q0 us    release time (ECU clock, wraps) */
    int32_t d_us;      /**< Q0 us    delay from s_src to actuation (measured or predicted) */
    uint32_t measured; /**< 1: d_us measured by an echo */
} ecu_cmd_t;

/** The command ring (caller-owned). */
typedef struct
{
    const aseha_timing_cfg_t *cfg;
    ecu_cmd_t c[ECU_RING]; /**< c[(head + i) % ECU_RING], i = 0 (oldest) .. n - 1 (newest) */
    uint32_t head;         /**< index of the oldest command */
    uint32_t n;            /**< commands held, 0..ECU_RING */
    /* apply times p_c = (src_c - k) T + d_c relative to s_k, made non-decreasing (FIFO), in
     * ring order from the oldest; valid for slot pa_k until the ring changes */
    int64_t pa[ECU_RING]; /**< Q0 us */
    uint32_t pa_k;        /**< the slot they are relative to */
    uint32_t pa_valid;    /**< 1: pa[] is current for pa_k */
} ecu_timing_t;

/** The applied command over an interval: n pieces (len_us[i], u_nA[i]) in time order. */
typedef struct
{
    int32_t len_us[ECU_SEG_MAX]; /**< Q0 us, > 0 except for an empty interval */
    int32_t u_nA[ECU_SEG_MAX];   /**< Q0 nA */
    uint32_t n;                  /**< 1..ECU_SEG_MAX */
} ecu_segments_t;

/**
 * @brief  Bind the ring to the timing configuration and empty it.
 * @param[out] t    instance (caller-owned).
 * @param[in]  cfg  timing configuration (kept by reference; must outlive t).
 *
 * <b>Scaling and overflow behaviour:</b> none (no arithmetic).
 */
void ecu_timing_init(ecu_timing_t *t, const aseha_timing_cfg_t *cfg);

/**
 * @brief  Forget every command.
 * @param[in,out] t  instance.
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void ecu_timing_reset(ecu_timing_t *t);

/**
 * @brief  The echo of the sample of slot k: measure the named command, re-predict the others.
 * @param[in,out] t          instance (no effect with compensation off).
 * @param[in]     k          slot of the sample.
 * @param[in]     src        slot of the command the plant had in effect at s_k.
 * @param[in]     age_valid  0: the age is unknown (no measurement; the re-prediction and the
 *                           "not applied yet" rule still use src).
 * @param[in]     age_us     Q0 us  how long that command had been in effect at s_k.
 *
 * <b>Scaling and overflow behaviour:</b> (k - src) T - age in int64, saturated to int32;
 * predictions as ecu_timing_dhat(); "newer than src" is the modular slot order.
 */
void ecu_timing_echo(ecu_timing_t *t, uint32_t k, uint32_t src, uint32_t age_valid,
                     uint32_t age_us);

/**
 * @brief  Predicted delay from s_src to actuation of a command released at r_us.
 * @param[in] t     instance.
 * @param[in] src   slot the command is computed for.
 * @param[in] r_us  its release time (ECU clock).
 * @return Q0 us, >= 0: 0 with compensation off, d0 before any measurement, else
 *         d_m + (r - r_m) - (src - src_m) T.
 *
 * <b>Scaling and overflow behaviour:</b> the differences are modular (uint32) and taken as
 * signed; the sum is formed in int64 and clamped to [0, INT32_MAX].
 */
int32_t ecu_timing_dhat(const ecu_timing_t *t, uint32_t src, uint32_t r_us);

/**
 * @brief  Append a command (the oldest is dropped when the ring is full).
 * @param[in,out] t     instance.
 * @param[in]     src   slot it was computed for.
 * @param[in]     u_nA  Q0 nA value.
 * @param[in]     r_us  release time.
 * @param[in]     d_us  Q0 us predicted delay (ignored with compensation off: 0, measured).
 *
 * <b>Scaling and overflow behaviour:</b> none.
 */
void ecu_timing_add(ecu_timing_t *t, uint32_t src, int32_t u_nA, uint32_t r_us, int32_t d_us);

/**
 * @brief  Compute the apply times of the commands relative to s_k once (ecu_timing_segments()
 *         and ecu_timing_hb() for the same k then only look them up).
 * @param[in,out] t  instance.
 * @param[in]     k  reference slot.
 *
 * <b>Scaling and overflow behaviour:</b> (src - k) T + d in int64 (no wrap for any slot
 * distance); the running maximum makes them non-decreasing.  Invalidated by
 * ecu_timing_echo(), ecu_timing_add() and ecu_timing_reset().
 */
void ecu_timing_prepare(ecu_timing_t *t, uint32_t k);

/**
 * @brief  The applied command over [t0, t1] (us relative to s_k) as pieces.
 * @param[in]  t       instance.
 * @param[in]  k       reference slot.
 * @param[in]  t0_us   Q0 us start, relative to s_k.
 * @param[in]  t1_us   Q0 us end, t1 >= t0 (Requires).
 * @param[out] seg     pieces in time order, lengths summing to t1 - t0; an empty ring gives
 *                     one piece of u = 0.
 *
 * <b>Scaling and overflow behaviour:</b> apply times (src - k) T + d in int64 (no wrap for
 * any slot distance), clamped to the interval before they are stored as int32.
 */
void ecu_timing_segments(const ecu_timing_t *t, uint32_t k, int32_t t0_us, int32_t t1_us,
                         ecu_segments_t *seg);

/**
 * @brief  h b_avg(t0, t1): the integral of gamma_u(u) u + d_phy over an interval of length h.
 * @param[in]     t       instance.
 * @param[in]     k       reference slot.
 * @param[in]     t0_us   Q0 us start, relative to s_k.
 * @param[in]     t1_us   Q0 us end, t1 > t0 (Requires).
 * @param[in]     h_q39   Q39 s  h = (t1 - t0) us, |h| < 2^-8 s.
 * @param[in,out] m       model instance (a gamma not yet computed for the terms is computed).
 * @param[in,out] terms   model terms of the interval's start sample (gamma cached in it).
 * @return h b in Q38 m/s^2 (int64).
 *
 * <b>Scaling and overflow behaviour:</b> per piece h gamma (Q39 x Q38 -> Q46, rounded and
 * saturated) times u (Q0) -> Q38 rounded; for more than one piece each is weighted by
 * n_i / (t1 - t0) with one rounded division (error <= 0.5 LSB of Q38 per piece); plus
 * h d_phy (Q39 x Q20 -> Q38, rounded).  |h b| < 2^52 for every int32 u and gamma.
 */
int64_t ecu_timing_hb(const ecu_timing_t *t, uint32_t k, int32_t t0_us, int32_t t1_us,
                      int32_t h_q39, aseha_model_t *m, aseha_terms_t *terms);

/**
 * @brief  Signed difference a - b of two modular (uint32) counters.
 * @param[in] a  counter (slot or us).
 * @param[in] b  counter.
 * @return a - b in (-2^31, 2^31], as int64.
 *
 * <b>Scaling and overflow behaviour:</b> exact modulo 2^32; no implementation-defined
 * conversion (the upper half of the unsigned difference is mapped explicitly).
 */
int64_t ecu_timing_diff(uint32_t a, uint32_t b);

#endif /* ECU_TIMING_H */
