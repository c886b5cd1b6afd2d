/* lcan_io.c - receive, send and close of lcan.h on a descriptor that carries struct can_frame
 * records (a SocketCAN raw socket or the fd driver's AF_UNIX SOCK_SEQPACKET socket). */
#include "lcan.h"

#include <errno.h>
#include <fcntl.h>
#include <linux/can.h>
#include <string.h>
#include <sys/socket.h>
#include <sys/uio.h>
#include <time.h>
#include <unistd.h>

int lcan_fd_of(const lcan_t *c)
{
    return c->fd;
}

int lcan_setup_fd(int fd)
{
    const int on = 1;
    const int fl = fcntl(fd, F_GETFL);
    if ((fl < 0) || (fcntl(fd, F_SETFL, fl | O_NONBLOCK) != 0)) {
        return -errno;
    }
    if (setsockopt(fd, SOL_SOCKET, SO_TIMESTAMPNS, &on, (socklen_t)sizeof on) != 0) {
        return -errno;
    }
    return 0;
}

int lcan_recv(lcan_t *c, lcan_frame_t *f)
{
    struct can_frame cf;
    struct iovec iov;
    struct msghdr msg;
    union {
        char buf[CMSG_SPACE(sizeof(struct timespec))];
        struct cmsghdr align;
    } ctl;
    struct cmsghdr *cm;
    ssize_t n;
    memset(&msg, 0, sizeof msg);
    iov.iov_base = &cf;
    iov.iov_len = sizeof cf;
    msg.msg_iov = &iov;
    msg.msg_iovlen = 1;
    msg.msg_control = ctl.buf;
    msg.msg_controllen = sizeof ctl.buf;
    for (;;) {
        n = recvmsg(c->fd, &msg, MSG_DONTWAIT);
        if (n >= 0) {
            break;
        }
        if ((errno == EAGAIN) || (errno == EWOULDBLOCK)) {
            return 0;
        }
        if (errno != EINTR) {
            return -errno;
        }
    }
    if (n == 0) {
        return -ECONNRESET; /* the fd driver's peer closed its end */
    }
    if (((size_t)n != sizeof cf) || ((msg.msg_flags & MSG_TRUNC) != 0)) {
        return -EPROTO; /* not a classic CAN frame (the fd driver's peer sent something else) */
    }
    f->id = cf.can_id;
    f->dlc = (cf.len <= 8U) ? cf.len : 8U;
    memcpy(f->data, cf.data, sizeof f->data);
    f->stamped = 0;
    for (cm = CMSG_FIRSTHDR(&msg); cm != NULL; cm = CMSG_NXTHDR(&msg, cm)) {
        if ((cm->cmsg_level == SOL_SOCKET) && (cm->cmsg_type == SCM_TIMESTAMPNS)) {
            struct timespec ts;
            memcpy(&ts, CMSG_DATA(cm), sizeof ts);
            f->rx_ns = ((int64_t)ts.tv_sec * 1000000000) + (int64_t)ts.tv_nsec;
            f->stamped = 1;
        }
    }
    if (f->stamped == 0) {
        struct timespec ts;
        (void)clock_gettime(CLOCK_REALTIME, &ts);
        f->rx_ns = ((int64_t)ts.tv_sec * 1000000000) + (int64_t)ts.tv_nsec;
    }
    return 1;
}

int lcan_send(lcan_t *c, uint32_t id, const uint8_t *data, uint8_t len)
{
    struct can_frame cf;
    ssize_t n;
    if (len > 8U) {
        return -EINVAL;
    }
    memset(&cf, 0, sizeof cf);
    cf.can_id = id;
    cf.len = len;
    memcpy(cf.data, data, len);
    do {
        n = send(c->fd, &cf, sizeof cf, MSG_DONTWAIT | MSG_NOSIGNAL);
    } while ((n < 0) && (errno == EINTR));
    if (n < 0) {
        return -errno;
    }
    return ((size_t)n == sizeof cf) ? 0 : -EIO;
}

void lcan_close(lcan_t *c)
{
    if (c->fd >= 0) {
        (void)close(c->fd);
        c->fd = -1;
    }
}
