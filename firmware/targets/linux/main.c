/*
 * main.c - the Linux virtual ECU: the ECU firmware (firmware/src) and its task glue
 * (targets/common/ecu_task.c) on a SocketCAN raw socket, released in real time.  Only this
 * directory is target code: the main loop, the CAN driver (lcan.h) and the clock.
 *
 *   aseha-ecu-linux -i IFACE [-d SECONDS] [-e EPOCH_US] [-c CONFIG_FILE] [-A AMPLITUDE_M]
 *                   [-F FREQ_HZ] [-r arrival|timer] [-k SLOWDOWN]
 *
 *   -i IFACE    SocketCAN interface (e.g. vcan0): a CAN_RAW socket, no filter, kernel receive
 *               time stamps (SO_TIMESTAMPNS, CLOCK_REALTIME).  Missing, down or not CAN: one line
 *               on stderr naming it and how to create it, exit 2.  (The fd test build,
 *               aseha-ecu-linux-fd-san, takes the number of an inherited AF_UNIX SOCK_SEQPACKET
 *               descriptor instead: lcan_fd.c.)
 *   -d SECONDS  run time (default 0: until SIGINT or SIGTERM).
 *   -e EPOCH_US the CLOCK_REALTIME instant (us since the Unix epoch) at which the plant samples
 *               slot 0; slot k is sampled at EPOCH_US + k T.  Without -e the epoch is the whole
 *               second (floor) of the kernel receive time stamp of the first PlantSensors frame
 *               that passes the E2E and plausibility checks with alive counter 1: the plant's
 *               default is to start on a whole second, and the ECU must be running before it
 *               (frames received before that one are counted as pre_epoch and not used).
 *               EPOCH_US must lie within 30 min of now.
 *   -c FILE     the raw bytes of an aseha_config_t (exactly sizeof(aseha_config_t) bytes, this
 *               build's layout version; e.g. written from Python through cffi); default: the
 *               compiled default configuration.  T = tim.T_us of the configuration.
 *   -A, -F      reference x_d(t) = A sin(2 pi F t), t = k T (defaults 0.05 m, 0.5 Hz).
 *   -r MODE     release "arrival" (default: a sample of a newer slot releases the task at its
 *               receive time; a bridged release at the deadline 1.5 T after it, T after a
 *               bridged one) or "timer" (every T at T/2 after each sampling instant, the newest
 *               sample if any).
 *   -k SLOWDOWN an integer K in 1..1000 (default 1): the bench runs K times slower than real
 *               time, a bench microsecond lasting K wall microseconds (for a machine too slow
 *               for the 1 kHz loop, e.g. an emulated guest; the plant must use the same K).
 *               Lateness and latency stay in wall time; a late release is one more than K T/2
 *               after its due instant.
 *
 * Time base of the task: t = floor((CLOCK_REALTIME us - EPOCH_US) / K) modulo 2^32 (grid phase 0).  The
 * loop drains the socket (each frame to ecu_task_rx() at its receive stamp, after every
 * deadline before that stamp has fired: events in time order; a stamp earlier than the last
 * event, a frame that came in while a deadline fired, is taken as that event's time), fires the
 * deadlines ecu_task_deadline() names up to now (ecu_task_timer()), then waits in ppoll() for a
 * frame until the next deadline, and for a deadline that ppoll reached early, in
 * clock_nanosleep(CLOCK_REALTIME, TIMER_ABSTIME).  The task's frames (ValveCommand every
 * release, EcuStatus1/2 every 10th) are queued by ecu_task_io_t.can_send and written to the
 * socket right after the release returns.  Not permitted mlockall / SCHED_FIFO (EPERM) are
 * ignored; the output says what was granted.
 *
 * Output on exit (-d elapsed, SIGINT or SIGTERM): ONE JSON object on stdout (README.md lists
 * the fields), exit 0; exit 1 (after the JSON) when the interface failed while running; exit 2,
 * one line on stderr, for a bad option, configuration file or interface.
 */
#include <errno.h>
#include <fcntl.h>
#include <math.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/mman.h>
#include <sys/prctl.h>
#include <time.h>
#include <unistd.h>

#include "aseha_config.h"
#include "ecu.h"
#include "ecu_task.h"
#include "hist.h"
#include "lcan.h"
#include "ref_sine.h"

#define PROG "aseha-ecu-linux"
#define USAGE                                                                                     \
    "usage: " PROG " -i IFACE [-d SECONDS] [-e EPOCH_US] [-c CONFIG_FILE] [-A AMPLITUDE_M] [-F " \
    "FREQ_HZ] [-r arrival|timer] [-k SLOWDOWN]"
#define EXIT_USAGE 2
#define EXIT_BUS 1
#define NS_PER_US 1000
#define NS_PER_S 1000000000LL
#define US_PER_S 1000000LL
#define EPOCH_WINDOW_US (30LL * 60LL * US_PER_S)
#define TXQ_LEN 8U
#define SENSORS_ID 0x110U
#define SCHED_PRIO 80
#define T_US_MAX 3900

typedef struct {
    const char *iface;
    double duration_s;
    int have_epoch;
    int64_t epoch_us;
    const char *config;
    double amplitude_m;
    double freq_hz;
    uint32_t release;
    int64_t slowdown; /* K >= 1: a bench us lasts K wall us */
} opts_t;

typedef struct {
    uint32_t id;
    uint8_t len;
    uint8_t data[8];
} txq_entry_t;

/* Everything the program owns (one instance, static: no heap). */
typedef struct {
    lcan_t bus;
    ecu_task_t task;
    ecu_task_io_t io;
    aseha_config_t cfg;
    ref_sine_t ref;
    uint32_t period_us;
    int epoch_known;
    int64_t epoch_us;
    int64_t slowdown; /* K >= 1: a bench us lasts K wall us */
    uint32_t last_event; /* task time of the last event (frame or deadline) */
    int have_event;
    txq_entry_t txq[TXQ_LEN];
    uint32_t txn;
    uint32_t txq_overflow;
    int64_t pending_rx_ns; /* receive stamp of the sample the next timer release would use */
    uint64_t rx_frames;    /* frames read from the interface */
    uint64_t pre_epoch;    /* of which before the epoch was known (not given to the task) */
    uint64_t rx_unstamped; /* of which without a kernel time stamp */
    uint64_t tx_frames;    /* frames written */
    uint64_t tx_full;      /* writes refused with EAGAIN / ENOBUFS */
    uint64_t tx_errors;    /* writes refused otherwise */
    uint64_t late_releases; /* timer / bridging releases more than T/2 after their due instant */
    int bus_errno;         /* receive error that stopped the loop (0: none) */
    int last_tx_errno;
    int mlocked;
    int sched_fifo;
    hist_t latency; /* sample's kernel receive stamp -> its ValveCommand written */
    hist_t exec;    /* ecu_task_rx() / ecu_task_timer() calls that released */
    hist_t lateness; /* timer / bridging releases: CLOCK_REALTIME at the call - due instant */
} app_t;

static app_t g_app;
static volatile sig_atomic_t g_stop;

static void on_signal(int sig)
{
    g_stop = sig;
}

static int64_t clock_ns(clockid_t id)
{
    struct timespec ts;
    (void)clock_gettime(id, &ts);
    return ((int64_t)ts.tv_sec * NS_PER_S) + (int64_t)ts.tv_nsec;
}

static int32_t mdiff(uint32_t a, uint32_t b)
{
    const uint32_t d = a - b;
    return (d <= 0x7FFFFFFFU) ? (int32_t)d : (int32_t)(d - 0x80000000U) - 0x7FFFFFFF - 1;
}

/* floor(n / d) for d > 0 (C99 division truncates toward zero) */
static int64_t floor_div(int64_t n, int64_t d)
{
    const int64_t q = n / d;
    return ((n % d) < 0) ? (q - 1) : q;
}

/* CLOCK_REALTIME ns -> the task's time stamp (bench us since the epoch, modulo 2^32) */
static uint32_t task_time(const app_t *a, int64_t ns)
{
    return (uint32_t)(uint64_t)floor_div((ns / NS_PER_US) - a->epoch_us, a->slowdown);
}

/* a task time stamp -> CLOCK_REALTIME ns, taking the one within 2^31 us of now_ns */
static int64_t abs_ns(const app_t *a, uint32_t t, int64_t now_ns)
{
    const int64_t now_us = now_ns / NS_PER_US;
    return (now_us + ((int64_t)mdiff(t, task_time(a, now_ns)) * a->slowdown)) * NS_PER_US;
}

/* ---- task I/O ------------------------------------------------------------------------------ */
static int app_can_send(void *ctx, uint32_t id, const uint8_t *data, uint8_t len)
{
    app_t *a = (app_t *)ctx;
    txq_entry_t *e;
    if ((a->txn >= TXQ_LEN) || (len > 8U)) {
        a->txq_overflow++;
        return -1;
    }
    e = &a->txq[a->txn];
    e->id = id;
    e->len = len;
    memset(e->data, 0, sizeof e->data);
    memcpy(e->data, data, len);
    a->txn++;
    return 0;
}

static int app_reference(void *ctx, uint32_t k, ecu_task_ref_t *ref)
{
    const app_t *a = (const app_t *)ctx;
    ref_sine_at(&a->ref, k, ref);
    return 0;
}

/* Write the frames the last call queued; sample_ns >= 0: the ValveCommand's sample stamp. */
static void flush_tx(app_t *a, int64_t sample_ns)
{
    uint32_t i;
    for (i = 0U; i < a->txn; i++) {
        const txq_entry_t *e = &a->txq[i];
        const int rc = lcan_send(&a->bus, e->id, e->data, e->len);
        if (rc == 0) {
            a->tx_frames++;
            if ((e->id == ECU_TASK_ID_VALVE) && (sample_ns >= 0)) {
                hist_add(&a->latency, clock_ns(CLOCK_REALTIME) - sample_ns);
            }
        } else {
            if ((rc == -EAGAIN) || (rc == -EWOULDBLOCK) || (rc == -ENOBUFS)) {
                a->tx_full++;
            } else {
                a->tx_errors++;
            }
            a->last_tx_errno = -rc;
        }
    }
    a->txn = 0U;
}

static void note_event(app_t *a, uint32_t t)
{
    if ((a->have_event == 0) || (mdiff(t, a->last_event) > 0)) {
        a->last_event = t;
        a->have_event = 1;
    }
}

/* Fire every deadline up to limit (before it when strict). */
static void fire_due(app_t *a, uint32_t limit, int strict)
{
    uint32_t when;
    while (ecu_task_deadline(&a->task, &when) != 0) {
        const int32_t d = mdiff(when, limit);
        const uint32_t bridged = a->task.bridged;
        int64_t now;
        int64_t due;
        int64_t t0;
        int ran;
        if ((d > 0) || ((d == 0) && (strict != 0))) {
            return;
        }
        now = clock_ns(CLOCK_REALTIME);
        due = abs_ns(a, when, now);
        t0 = clock_ns(CLOCK_MONOTONIC);
        ran = ecu_task_timer(&a->task);
        if (ran != 0) {
            hist_add(&a->exec, clock_ns(CLOCK_MONOTONIC) - t0);
            hist_add(&a->lateness, now - due);
            if ((now - due) > ((int64_t)a->period_us * NS_PER_US * a->slowdown / 2)) {
                a->late_releases++;
            }
        }
        note_event(a, when);
        flush_tx(a, ((ran != 0) && (a->task.bridged == bridged)) ? a->pending_rx_ns : -1);
    }
}

/* Without -e: is f the frame that fixes the epoch (PlantSensors accepted with counter 1)? */
static int is_epoch_frame(const lcan_frame_t *f)
{
    static ecu_can_t probe;
    if ((f->id != SENSORS_ID) || (ecu_can_init(&probe, NULL) != 0)) {
        return 0;
    }
    return (ecu_can_rx(&probe, f->id, f->dlc, f->data, 0U) == ECU_CAN_ACCEPTED) &&
           (probe.mailbox.counter == 1U);
}

static void deliver(app_t *a, const lcan_frame_t *f)
{
    uint32_t t;
    uint32_t seq;
    uint32_t late;
    int64_t t0;
    int ran;
    a->rx_frames++;
    if (f->stamped == 0) {
        a->rx_unstamped++;
    }
    if (a->epoch_known == 0) {
        if (is_epoch_frame(f) == 0) {
            a->pre_epoch++;
            return;
        }
        a->epoch_us = (f->rx_ns / NS_PER_S) * US_PER_S;
        a->epoch_known = 1;
    }
    t = task_time(a, f->rx_ns);
    if ((a->have_event != 0) && (mdiff(t, a->last_event) < 0)) {
        t = a->last_event; /* came in while a deadline fired: after it */
    }
    fire_due(a, t, 1);
    seq = a->task.can.mailbox.seq;
    late = a->task.late;
    t0 = clock_ns(CLOCK_MONOTONIC);
    ran = ecu_task_rx(&a->task, f->id, f->dlc, f->data, t);
    if (ran != 0) {
        hist_add(&a->exec, clock_ns(CLOCK_MONOTONIC) - t0);
    } else if ((a->task.have_pending != 0U) && (a->task.can.mailbox.seq != seq) &&
               (a->task.late == late)) {
        a->pending_rx_ns = f->rx_ns; /* the sample a timer release will use */
    }
    note_event(a, t);
    flush_tx(a, (ran != 0) ? f->rx_ns : -1);
}

/* ---- options and configuration ------------------------------------------------------------- */
static int usage_error(const char *what, const char *arg)
{
    (void)fprintf(stderr, PROG ": %s%s%s (" USAGE ")\n", what, (arg != NULL) ? " " : "",
                  (arg != NULL) ? arg : "");
    return EXIT_USAGE;
}

static int parse_double(const char *s, double lo, double hi, double *out)
{
    char *end = NULL;
    double v;
    errno = 0;
    v = strtod(s, &end);
    if ((errno != 0) || (end == s) || (*end != '\0') || !isfinite(v) || (v < lo) || (v > hi)) {
        return -1;
    }
    *out = v;
    return 0;
}

static int parse_opts(int argc, char **argv, opts_t *o)
{
    int c;
    char *end = NULL;
    o->iface = NULL;
    o->duration_s = 0.0;
    o->have_epoch = 0;
    o->epoch_us = 0;
    o->config = NULL;
    o->amplitude_m = 0.05;
    o->freq_hz = 0.5;
    o->release = ECU_TASK_RELEASE_ARRIVAL;
    o->slowdown = 1;
    opterr = 0;
    while ((c = getopt(argc, argv, ":i:d:e:c:A:F:r:k:")) != -1) {
        char opt[3] = {'-', (char)optopt, '\0'};
        switch (c) {
        case 'i':
            o->iface = optarg;
            break;
        case 'd':
            if (parse_double(optarg, 0.0, 1e7, &o->duration_s) != 0) {
                return usage_error("-d SECONDS must be a number of seconds >= 0, not", optarg);
            }
            break;
        case 'e':
            errno = 0;
            o->epoch_us = (int64_t)strtoll(optarg, &end, 10);
            if ((errno != 0) || (end == optarg) || (*end != '\0') || (o->epoch_us <= 0)) {
                return usage_error("-e EPOCH_US must be a positive integer (us since the Unix "
                                   "epoch), not",
                                   optarg);
            }
            o->have_epoch = 1;
            break;
        case 'c':
            o->config = optarg;
            break;
        case 'k':
            errno = 0;
            o->slowdown = (int64_t)strtoll(optarg, &end, 10);
            if ((errno != 0) || (end == optarg) || (*end != '\0') || (o->slowdown < 1) ||
                (o->slowdown > 1000)) {
                return usage_error("-k SLOWDOWN must be an integer in 1..1000, not", optarg);
            }
            break;
        case 'A':
            if (parse_double(optarg, -1.0, 1.0, &o->amplitude_m) != 0) {
                return usage_error("-A AMPLITUDE_M must be a number of metres in [-1, 1], not",
                                   optarg);
            }
            break;
        case 'F':
            if (parse_double(optarg, 0.0, 1e5, &o->freq_hz) != 0) {
                return usage_error("-F FREQ_HZ must be a frequency >= 0 Hz, not", optarg);
            }
            break;
        case 'r':
            if (strcmp(optarg, "arrival") == 0) {
                o->release = ECU_TASK_RELEASE_ARRIVAL;
            } else if (strcmp(optarg, "timer") == 0) {
                o->release = ECU_TASK_RELEASE_TIMER;
            } else {
                return usage_error("-r must be arrival or timer, not", optarg);
            }
            break;
        case ':':
            opt[1] = (char)optopt;
            return usage_error("option needs a value:", opt);
        default:
            opt[1] = (char)optopt;
            return usage_error("unknown option", opt);
        }
    }
    if (optind < argc) {
        return usage_error("unexpected argument", argv[optind]);
    }
    if (o->iface == NULL) {
        return usage_error("-i IFACE is required", NULL);
    }
    return 0;
}

static int config_error(const char *path, const char *why)
{
    (void)fprintf(stderr, PROG ": configuration file %s: %s\n", path, why);
    return EXIT_USAGE;
}

/* The raw bytes of an aseha_config_t from path into cfg. */
static int load_config(const char *path, aseha_config_t *cfg)
{
    unsigned char buf[sizeof(aseha_config_t) + 1U];
    size_t n = 0U;
    char why[160];
    const int fd = open(path, O_RDONLY);
    if (fd < 0) {
        return config_error(path, strerror(errno));
    }
    for (;;) {
        const ssize_t r = read(fd, buf + n, sizeof buf - n);
        if (r < 0) {
            if (errno == EINTR) {
                continue;
            }
            (void)snprintf(why, sizeof why, "%s", strerror(errno));
            (void)close(fd);
            return config_error(path, why);
        }
        if (r == 0) {
            break;
        }
        n += (size_t)r;
        if (n == sizeof buf) {
            break;
        }
    }
    (void)close(fd);
    if (n != sizeof(aseha_config_t)) {
        if (n == sizeof buf) {
            (void)snprintf(why, sizeof why, "more than %zu bytes", sizeof *cfg);
        } else {
            (void)snprintf(why, sizeof why, "%zu bytes", n);
        }
        (void)snprintf(why + strlen(why), sizeof why - strlen(why),
                       ", an aseha_config_t is exactly %zu bytes (its raw bytes)", sizeof *cfg);
        return config_error(path, why);
    }
    memcpy(cfg, buf, sizeof *cfg);
    if (cfg->version != ASEHA_CONFIG_VERSION) {
        (void)snprintf(why, sizeof why, "layout version %u, this build is version %u",
                       (unsigned)cfg->version, (unsigned)ASEHA_CONFIG_VERSION);
        return config_error(path, why);
    }
    if ((cfg->tim.T_us < 1) || (cfg->tim.T_us > T_US_MAX)) {
        (void)snprintf(why, sizeof why, "tim.T_us = %ld us, outside 1..%d", (long)cfg->tim.T_us,
                       T_US_MAX);
        return config_error(path, why);
    }
    return 0;
}

/* ---- real time ----------------------------------------------------------------------------- */
static void try_realtime(app_t *a)
{
    struct sched_param sp;
#ifndef ECU_LINUX_NO_MLOCK
    a->mlocked = (mlockall(MCL_CURRENT | MCL_FUTURE) == 0) ? 1 : 0;
#else
    a->mlocked = 0; /* sanitizer builds: their shadow memory is not to be locked */
#endif
    memset(&sp, 0, sizeof sp);
    sp.sched_priority = SCHED_PRIO;
    if (sp.sched_priority > sched_get_priority_max(SCHED_FIFO)) {
        sp.sched_priority = sched_get_priority_max(SCHED_FIFO);
    }
    a->sched_fifo = (sched_setscheduler(0, SCHED_FIFO, &sp) == 0) ? 1 : 0;
    (void)prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL); /* ppoll wakes at its timeout */
}

/* ---- output -------------------------------------------------------------------------------- */
static const char *mode_name(uint32_t m)
{
    static const char *const NAMES[4] = {"INIT", "RUN", "DEGRADED", "FAULT"};
    return (m < 4U) ? NAMES[m] : "?";
}

static void print_hist(const char *name, const hist_t *h, int last)
{
    (void)printf("\"%s\":{\"n\":%llu,\"p50\":%.0f,\"p99\":%.0f,\"max\":%.3f}%s", name,
                 (unsigned long long)h->n, hist_quantile_us(h, 0.5), hist_quantile_us(h, 0.99),
                 hist_max_us(h), (last != 0) ? "" : ",");
}

static void print_result(const app_t *a, const opts_t *o, double elapsed_s, const char *stop)
{
    const ecu_task_t *t = &a->task;
    const ecu_can_counters_t *c = &t->can.cnt;
    const uint64_t misses = a->late_releases + a->tx_full + a->tx_errors;
    (void)printf("{\"releases\":%lu,\"bridged\":%lu,\"late\":%lu,\"rx_frames\":%llu,"
                 "\"tx_frames\":%llu,",
                 (unsigned long)t->releases, (unsigned long)t->bridged, (unsigned long)t->late,
                 (unsigned long long)a->rx_frames, (unsigned long long)a->tx_frames);
    (void)printf("\"counters\":{\"unknown_id\":%u,\"wrong_dlc\":%u,\"crc_error\":%u,\"repeated\":%u,"
                 "\"wrong_sequence\":%u,\"range\":%u,\"stale\":%u,\"lost\":%u},",
                 (unsigned)c->unknown_id, (unsigned)c->wrong_dlc, (unsigned)c->crc_error,
                 (unsigned)c->repeated, (unsigned)c->wrong_sequence, (unsigned)c->range,
                 (unsigned)c->stale, (unsigned)c->lost);
    (void)printf("\"mode_changes\":%lu,\"final_mode\":\"%s\",", (unsigned long)t->mode_changes,
                 mode_name(t->mode));
    print_hist("latency_us", &a->latency, 0);
    print_hist("exec_us", &a->exec, 0);
    (void)printf("\"deadline_misses\":%llu,\"late_releases\":%llu,\"tx_full\":%llu,"
                 "\"tx_errors\":%llu,",
                 (unsigned long long)misses, (unsigned long long)a->late_releases,
                 (unsigned long long)a->tx_full, (unsigned long long)a->tx_errors);
    print_hist("release_lateness_us", &a->lateness, 0);
    (void)printf("\"rt\":{\"mlock\":%s,\"sched_fifo\":%s},", (a->mlocked != 0) ? "true" : "false",
                 (a->sched_fifo != 0) ? "true" : "false");
    (void)printf("\"slowdown\":%lld,", (long long)a->slowdown);
    (void)printf("\"release\":\"%s\",\"period_us\":%lu,\"epoch_us\":",
                 (o->release == ECU_TASK_RELEASE_TIMER) ? "timer" : "arrival",
                 (unsigned long)a->period_us);
    if (a->epoch_known != 0) {
        (void)printf("%lld", (long long)a->epoch_us);
    } else {
        (void)printf("null");
    }
    (void)printf(",\"epoch_from\":\"%s\",\"pre_epoch\":%llu,\"rx_unstamped\":%llu,"
                 "\"no_reference\":%lu,\"tx_refused_by_queue\":%lu,\"elapsed_s\":%.3f,"
                 "\"stop\":\"%s\",\"bus_error\":",
                 (o->have_epoch != 0) ? "option" : "first_sample", (unsigned long long)a->pre_epoch,
                 (unsigned long long)a->rx_unstamped, (unsigned long)t->no_ref,
                 (unsigned long)a->txq_overflow, elapsed_s, stop);
    if (a->bus_errno != 0) {
        (void)printf("\"%s\"}\n", strerror(a->bus_errno));
    } else {
        (void)printf("null}\n");
    }
    (void)fflush(stdout);
}

/* ---- main loop ----------------------------------------------------------------------------- */
static const char *run(app_t *a, const opts_t *o, const sigset_t *waitmask)
{
    const int64_t start = clock_ns(CLOCK_MONOTONIC);
    const int64_t end = start + (int64_t)llround(o->duration_s * (double)NS_PER_S);
    struct pollfd pfd;
    pfd.fd = lcan_fd_of(&a->bus);
    pfd.events = POLLIN;
    for (;;) {
        lcan_frame_t f;
        int rc;
        int64_t now;
        int64_t mono;
        int64_t wait = -1; /* ns; -1: no timeout */
        int64_t dl_ns = 0;
        int have_dl = 0;
        uint32_t when;
        struct timespec ts;
        while ((rc = lcan_recv(&a->bus, &f)) == 1) {
            deliver(a, &f);
        }
        if (rc < 0) {
            a->bus_errno = -rc;
            return "bus_error";
        }
        now = clock_ns(CLOCK_REALTIME);
        if (a->epoch_known != 0) {
            fire_due(a, task_time(a, now), 0);
            if (ecu_task_deadline(&a->task, &when) != 0) {
                have_dl = 1;
                dl_ns = abs_ns(a, when, now);
                wait = (dl_ns > now) ? (dl_ns - now) : 0;
            }
        }
        if (g_stop != 0) {
            return "signal";
        }
        mono = clock_ns(CLOCK_MONOTONIC);
        if (o->duration_s > 0.0) {
            if (mono >= end) {
                return "duration";
            }
            if ((wait < 0) || ((end - mono) < wait)) {
                wait = end - mono;
                have_dl = 0;
            }
        }
        ts.tv_sec = (time_t)(wait / NS_PER_S);
        ts.tv_nsec = (long)(wait % NS_PER_S);
        rc = ppoll(&pfd, 1, (wait < 0) ? NULL : &ts, waitmask);
        if ((rc < 0) && (errno != EINTR)) {
            a->bus_errno = errno;
            return "bus_error";
        }
        if ((rc == 0) && (have_dl != 0) && (clock_ns(CLOCK_REALTIME) < dl_ns)) {
            ts.tv_sec = (time_t)(dl_ns / NS_PER_S);
            ts.tv_nsec = (long)(dl_ns % NS_PER_S);
            (void)clock_nanosleep(CLOCK_REALTIME, TIMER_ABSTIME, &ts, NULL);
        }
    }
}

int main(int argc, char **argv)
{
    app_t *a = &g_app;
    opts_t o;
    ecu_task_config_t tc;
    sigset_t block;
    sigset_t waitmask;
    struct sigaction sa;
    char err[512];
    int64_t t0;
    const char *stop;
    int rc = parse_opts(argc, argv, &o);
    if (rc != 0) {
        return rc;
    }
    a->cfg = aseha_config_default;
    if ((o.config != NULL) && (load_config(o.config, &a->cfg) != 0)) {
        return EXIT_USAGE;
    }
    if (o.have_epoch != 0) {
        const int64_t now_us = clock_ns(CLOCK_REALTIME) / NS_PER_US;
        if (llabs(now_us - o.epoch_us) > EPOCH_WINDOW_US) {
            (void)snprintf(err, sizeof err, "%lld (now is %lld: more than 30 min apart)",
                           (long long)o.epoch_us, (long long)now_us);
            return usage_error("-e EPOCH_US must be near now, not", err);
        }
        a->epoch_us = o.epoch_us;
        a->epoch_known = 1;
    }
    a->period_us = (uint32_t)a->cfg.tim.T_us;
    a->slowdown = o.slowdown;
    a->ref.amplitude_m = o.amplitude_m;
    a->ref.freq_hz = o.freq_hz;
    a->ref.period_us = a->period_us;
    a->io.can_send = app_can_send;
    a->io.reference = app_reference;
    a->io.ctx = a;
    tc.release = o.release;
    tc.period_us = a->period_us;
    tc.bridge_us = a->period_us + (a->period_us / 2U);
    tc.phase_us = (o.release == ECU_TASK_RELEASE_TIMER) ? (a->period_us / 2U) : 0U;
    tc.grid_phase_us = 0U;
    if (ecu_task_init(&a->task, &a->io, &tc, &a->cfg) != 0) {
        (void)fprintf(stderr, PROG ": the ECU task refused its configuration\n");
        return EXIT_USAGE;
    }
    hist_reset(&a->latency);
    hist_reset(&a->exec);
    hist_reset(&a->lateness);
    a->pending_rx_ns = -1;
    rc = lcan_open(&a->bus, o.iface, err, sizeof err);
    if (rc != 0) {
        (void)fprintf(stderr, PROG ": %s\n", err);
        return rc;
    }
    memset(&sa, 0, sizeof sa);
    sa.sa_handler = on_signal;
    (void)sigemptyset(&sa.sa_mask);
    (void)sigaction(SIGINT, &sa, NULL);
    (void)sigaction(SIGTERM, &sa, NULL);
    (void)sigemptyset(&block);
    (void)sigaddset(&block, SIGINT);
    (void)sigaddset(&block, SIGTERM);
    (void)sigprocmask(SIG_BLOCK, &block, &waitmask); /* delivered only inside ppoll */
    (void)sigdelset(&waitmask, SIGINT);
    (void)sigdelset(&waitmask, SIGTERM);
    try_realtime(a);
    t0 = clock_ns(CLOCK_MONOTONIC);
    stop = run(a, &o, &waitmask);
    print_result(a, &o, (double)(clock_ns(CLOCK_MONOTONIC) - t0) / (double)NS_PER_S, stop);
    lcan_close(&a->bus);
    if (a->bus_errno != 0) {
        (void)fprintf(stderr, PROG ": %s: receive failed: %s\n", a->bus.name,
                      strerror(a->bus_errno));
        return EXIT_BUS;
    }
    return 0;
}
