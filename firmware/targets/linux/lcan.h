/*
 * lcan.h - the CAN driver interface of the Linux virtual ECU (main.c).
 *
 * Frames travel as struct can_frame (linux/can.h, 16 bytes: can_id with its EFF/RTR/ERR flag
 * bits, len 0..8, data) over a file descriptor; every received frame carries its kernel receive
 * time stamp (SO_TIMESTAMPNS, CLOCK_REALTIME).  lcan_io.c implements receive, send and close on
 * that descriptor; which descriptor it is, and so which bus, is the build-time seam:
 *
 *   lcan_socketcan.c  lcan_open("vcan0"): a SocketCAN raw socket bound to that interface
 *                     (aseha-ecu-linux, aseha-ecu-linux-san)
 *   lcan_fd.c         lcan_open("3"): an inherited AF_UNIX SOCK_SEQPACKET socket, one
 *                     struct can_frame per datagram in each direction; the kernel stamps a
 *                     datagram when it is sent (aseha-ecu-linux-fd-san: the host tests feed it
 *                     frames without a kernel that has CAN)
 *
 * Both descriptors are non-blocking: lcan_recv() returns 0 when nothing is queued (the caller
 * polls lcan_fd_of()), lcan_send() returns -EAGAIN / -ENOBUFS when the transmit queue is full
 * rather than blocking the task.
 */
#ifndef LCAN_H
#define LCAN_H

#include <stddef.h>
#include <stdint.h>

/* Exit code of the program for a bad interface (as for any bad input). */
#define LCAN_EXIT_USAGE 2

typedef struct {
    uint32_t id;   /* can_id as received: 11-bit identifier, or with CAN_EFF/RTR/ERR flag bits */
    uint8_t dlc;   /* payload length 0..8 */
    uint8_t data[8];
    int64_t rx_ns; /* kernel receive time stamp, CLOCK_REALTIME ns since the Unix epoch */
    int stamped;   /* 0: the kernel gave no time stamp, rx_ns is the time of the read */
} lcan_frame_t;

typedef struct {
    int fd;
    char name[64]; /* what lcan_open() was given */
} lcan_t;

/**
 * @brief  Open the bus named by iface (driver-specific, see the file comment).
 * @param[out] c       the handle.
 * @param[in]  iface   interface name (SocketCAN) or descriptor number (fd driver).
 * @param[out] err     one line (no newline) naming iface and the cause, when it fails.
 * @param[in]  errlen  size of err.
 * @return 0, or LCAN_EXIT_USAGE (the interface does not exist, is down, is not CAN, ...).
 */
int lcan_open(lcan_t *c, const char *iface, char *err, size_t errlen);

/* The descriptor to poll for POLLIN. */
int lcan_fd_of(const lcan_t *c);

/* Enable receive time stamps and make the descriptor non-blocking (lcan_open calls it);
 * 0, or -errno. */
int lcan_setup_fd(int fd);

/**
 * @brief  One received frame, if any.
 * @return 1 with *f filled, 0 when none is queued, -errno on a receive error.
 */
int lcan_recv(lcan_t *c, lcan_frame_t *f);

/**
 * @brief  Send one classic frame (len <= 8).
 * @return 0 when queued, -EAGAIN or -ENOBUFS when the transmit queue is full, another -errno
 *         on an error.
 */
int lcan_send(lcan_t *c, uint32_t id, const uint8_t *data, uint8_t len);

void lcan_close(lcan_t *c);

#endif /* LCAN_H */
