/* A minimal relay in C: the machine's own floor for the benchmark (c_relay.py).
 *
 * The same framing as commserver (a 4-byte big-endian length, then msgpack) and the
 * same behaviour as the Python relay (src/commserver/relay.py): "hello" registers a
 * name and is answered with "welcome"; "ping" with "pong"; a "send" frame is
 * forwarded, bytes unchanged, to the robot named in "to", or to every other robot for
 * "broadcast".  One thread, epoll, non-blocking sockets; what a socket cannot take at
 * once waits in that connection's output buffer (EPOLLOUT).  No model, no checks
 * beyond keeping the parser inside the frame.
 *
 *   cc -O2 -o relay relay.c && ./relay PORT      (prints "ready" once listening)
 */
#define _GNU_SOURCE
#include <arpa/inet.h>
#include <errno.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/epoll.h>
#include <sys/socket.h>
#include <unistd.h>

#define MAX_FDS 65536
#define MAX_FRAME (16u << 20)

typedef struct {
    int open;
    char *name;
    size_t name_len;
    unsigned char *in;
    size_t in_len, in_cap;
    unsigned char *out;
    size_t out_len, out_cap, out_sent;
    int want_out;
} conn_t;

static conn_t conns[MAX_FDS];
static int ep;

static const unsigned char WELCOME[] = {0, 0, 0, 14, 0x81, 0xa4, 't', 'y', 'p', 'e', 0xa7,
                                        'w', 'e', 'l', 'c', 'o', 'm', 'e'};
static const unsigned char PONG[] = {0, 0, 0, 15, 0x82, 0xa4, 't', 'y', 'p', 'e', 0xa4,
                                     'p', 'o', 'n', 'g', 0xa2, 'i', 'd', 0xc0};

static void grow(unsigned char **buf, size_t *cap, size_t need) {
    if (need <= *cap) return;
    size_t cap2 = *cap ? *cap : 65536;
    while (cap2 < need) cap2 *= 2;
    *buf = realloc(*buf, cap2);
    if (!*buf) { perror("realloc"); exit(1); }
    *cap = cap2;
}

static void close_conn(int fd) {
    conn_t *c = &conns[fd];
    epoll_ctl(ep, EPOLL_CTL_DEL, fd, NULL);
    close(fd);
    free(c->name); free(c->in); free(c->out);
    memset(c, 0, sizeof *c);
}

static void flush_out(int fd) {
    conn_t *c = &conns[fd];
    while (c->out_sent < c->out_len) {
        ssize_t n = send(fd, c->out + c->out_sent, c->out_len - c->out_sent, MSG_NOSIGNAL);
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            if (errno == EINTR) continue;
            c->out_len = c->out_sent = 0;  /* the reader side will see the close */
            return;
        }
        c->out_sent += (size_t)n;
    }
    if (c->out_sent == c->out_len) c->out_len = c->out_sent = 0;
    int want = c->out_len > 0;
    if (want != c->want_out) {
        struct epoll_event ev = {.events = EPOLLIN | (want ? EPOLLOUT : 0), .data.fd = fd};
        epoll_ctl(ep, EPOLL_CTL_MOD, fd, &ev);
        c->want_out = want;
    }
}

/* Queue bytes; written when the connection's turn to flush comes (after each read). */
static void queue_out(int fd, const unsigned char *data, size_t len) {
    conn_t *c = &conns[fd];
    grow(&c->out, &c->out_cap, c->out_len + len);
    memcpy(c->out + c->out_len, data, len);
    c->out_len += len;
}

/* --- just enough msgpack: skip any value, read a str ------------------------------ */

static int skip(const unsigned char **p, const unsigned char *end, int depth);

static int need(const unsigned char *p, const unsigned char *end, size_t n) {
    return (size_t)(end - p) >= n;
}

static uint32_t be(const unsigned char *p, int n) {
    uint32_t v = 0;
    for (int i = 0; i < n; i++) v = (v << 8) | p[i];
    return v;
}

static int skip_n(const unsigned char **p, const unsigned char *end, size_t n) {
    if (!need(*p, end, n)) return -1;
    *p += n;
    return 0;
}

static int skip_items(const unsigned char **p, const unsigned char *end, uint32_t n, int depth) {
    for (uint32_t i = 0; i < n; i++)
        if (skip(p, end, depth + 1) < 0) return -1;
    return 0;
}

static int skip(const unsigned char **p, const unsigned char *end, int depth) {
    if (depth > 64 || !need(*p, end, 1)) return -1;
    unsigned char b = *(*p)++;
    if (b <= 0x7f || b >= 0xe0 || b == 0xc0 || b == 0xc2 || b == 0xc3) return 0;
    if ((b & 0xe0) == 0xa0) return skip_n(p, end, b & 0x1f);
    if ((b & 0xf0) == 0x90) return skip_items(p, end, b & 0x0f, depth);
    if ((b & 0xf0) == 0x80) return skip_items(p, end, 2u * (b & 0x0f), depth);
    switch (b) {
    case 0xcc: case 0xd0: return skip_n(p, end, 1);
    case 0xcd: case 0xd1: return skip_n(p, end, 2);
    case 0xca: case 0xce: case 0xd2: return skip_n(p, end, 4);
    case 0xcb: case 0xcf: case 0xd3: return skip_n(p, end, 8);
    case 0xd4: return skip_n(p, end, 2);
    case 0xd5: return skip_n(p, end, 3);
    case 0xd6: return skip_n(p, end, 5);
    case 0xd7: return skip_n(p, end, 9);
    case 0xd8: return skip_n(p, end, 17);
    case 0xc4: case 0xd9: if (!need(*p, end, 1)) return -1; return skip_n(p, end, 1 + (*p)[0]);
    case 0xc5: case 0xda: if (!need(*p, end, 2)) return -1; return skip_n(p, end, 2 + be(*p, 2));
    case 0xc6: case 0xdb: if (!need(*p, end, 4)) return -1; return skip_n(p, end, 4 + be(*p, 4));
    case 0xc7: if (!need(*p, end, 1)) return -1; return skip_n(p, end, 2 + (*p)[0]);
    case 0xc8: if (!need(*p, end, 2)) return -1; return skip_n(p, end, 3 + be(*p, 2));
    case 0xc9: if (!need(*p, end, 4)) return -1; return skip_n(p, end, 5 + be(*p, 4));
    case 0xdc: if (!need(*p, end, 2)) return -1; *p += 2; return skip_items(p, end, be(*p - 2, 2), depth);
    case 0xdd: if (!need(*p, end, 4)) return -1; *p += 4; return skip_items(p, end, be(*p - 4, 4), depth);
    case 0xde: if (!need(*p, end, 2)) return -1; *p += 2; return skip_items(p, end, 2u * be(*p - 2, 2), depth);
    case 0xdf: if (!need(*p, end, 4)) return -1; *p += 4; return skip_items(p, end, 2u * be(*p - 4, 4), depth);
    }
    return -1;  /* 0xc1: never used */
}

/* A str at *p: its bytes and length, or -1 if the value is not a str. */
static int read_str(const unsigned char **p, const unsigned char *end, const unsigned char **s,
                    size_t *n) {
    if (!need(*p, end, 1)) return -1;
    unsigned char b = **p;
    size_t head;
    if ((b & 0xe0) == 0xa0) { head = 1; *n = b & 0x1f; }
    else if (b == 0xd9 && need(*p, end, 2)) { head = 2; *n = (*p)[1]; }
    else if (b == 0xda && need(*p, end, 3)) { head = 3; *n = be(*p + 1, 2); }
    else if (b == 0xdb && need(*p, end, 5)) { head = 5; *n = be(*p + 1, 4); }
    else return -1;
    if (!need(*p, end, head + *n)) return -1;
    *s = *p + head;
    *p += head + *n;
    return 0;
}

static int is(const unsigned char *s, size_t n, const char *lit) {
    return n == strlen(lit) && memcmp(s, lit, n) == 0;
}

static int max_fd = 0;

static int find_peer(const unsigned char *name, size_t len) {
    /* A linear scan: the benchmark's workloads hold a hundred or so robots. */
    for (int fd = 0; fd <= max_fd; fd++)
        if (conns[fd].open && conns[fd].name && conns[fd].name_len == len &&
            memcmp(conns[fd].name, name, len) == 0)
            return fd;
    return -1;
}

static void frame(int fd, const unsigned char *whole, size_t len) {
    const unsigned char *p = whole + 4, *end = whole + len;
    uint32_t pairs;
    unsigned char b = *p;
    if ((b & 0xf0) == 0x80) { pairs = b & 0x0f; p += 1; }
    else if (b == 0xde && need(p, end, 3)) { pairs = be(p + 1, 2); p += 3; }
    else if (b == 0xdf && need(p, end, 5)) { pairs = be(p + 1, 4); p += 5; }
    else return;
    const unsigned char *type = NULL, *to = NULL, *name = NULL;
    size_t type_n = 0, to_n = 0, name_n = 0;
    for (uint32_t i = 0; i < pairs; i++) {
        const unsigned char *k, *v;
        size_t kn, vn;
        if (read_str(&p, end, &k, &kn) < 0) return;
        const unsigned char *at = p;
        if (read_str(&at, end, &v, &vn) == 0 &&
            (is(k, kn, "type") || is(k, kn, "to") || is(k, kn, "name"))) {
            if (is(k, kn, "type")) { type = v; type_n = vn; }
            else if (is(k, kn, "to")) { to = v; to_n = vn; }
            else { name = v; name_n = vn; }
            p = at;
        } else if (skip(&p, end, 0) < 0) {
            return;
        }
    }
    if (!type) return;
    conn_t *c = &conns[fd];
    if (is(type, type_n, "hello") && name) {
        free(c->name);
        c->name = malloc(name_n + 1);
        memcpy(c->name, name, name_n);
        c->name_len = name_n;
        queue_out(fd, WELCOME, sizeof WELCOME);
    } else if (is(type, type_n, "ping")) {
        queue_out(fd, PONG, sizeof PONG);
    } else if (is(type, type_n, "send") && to) {
        if (is(to, to_n, "broadcast")) {
            for (int other = 0; other <= max_fd; other++)
                if (other != fd && conns[other].open && conns[other].name) {
                    queue_out(other, whole, len);
                    flush_out(other);
                }
        } else {
            int peer = find_peer(to, to_n);
            if (peer >= 0) { queue_out(peer, whole, len); flush_out(peer); }
        }
    }
}

static void readable(int fd) {
    conn_t *c = &conns[fd];
    for (;;) {
        grow(&c->in, &c->in_cap, c->in_len + 262144);
        ssize_t n = recv(fd, c->in + c->in_len, c->in_cap - c->in_len, 0);
        if (n == 0) { close_conn(fd); return; }
        if (n < 0) {
            if (errno == EAGAIN || errno == EWOULDBLOCK) break;
            if (errno == EINTR) continue;
            close_conn(fd);
            return;
        }
        c->in_len += (size_t)n;
        size_t off = 0;
        while (c->in_len - off >= 4) {
            uint32_t len = be(c->in + off, 4);
            if (len == 0 || len > MAX_FRAME) { close_conn(fd); return; }
            if (c->in_len - off - 4 < len) break;
            frame(fd, c->in + off, 4 + (size_t)len);
            if (!conns[fd].open) return;
            off += 4 + (size_t)len;
        }
        memmove(c->in, c->in + off, c->in_len - off);
        c->in_len -= off;
        if ((size_t)n < 262144) break;  /* drained this socket for now */
    }
    flush_out(fd);
}

int main(int argc, char **argv) {
    if (argc < 2) { fprintf(stderr, "usage: relay PORT\n"); return 2; }
    signal(SIGPIPE, SIG_IGN);
    int lfd = socket(AF_INET, SOCK_STREAM | SOCK_NONBLOCK, 0);
    int one = 1;
    setsockopt(lfd, SOL_SOCKET, SO_REUSEADDR, &one, sizeof one);
    struct sockaddr_in addr = {.sin_family = AF_INET, .sin_port = htons((uint16_t)atoi(argv[1]))};
    addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    if (bind(lfd, (struct sockaddr *)&addr, sizeof addr) < 0 || listen(lfd, 4096) < 0) {
        perror("bind/listen");
        return 1;
    }
    ep = epoll_create1(0);
    struct epoll_event ev = {.events = EPOLLIN, .data.fd = lfd};
    epoll_ctl(ep, EPOLL_CTL_ADD, lfd, &ev);
    printf("ready\n");
    fflush(stdout);
    struct epoll_event events[256];
    for (;;) {
        int n = epoll_wait(ep, events, 256, -1);
        if (n < 0 && errno == EINTR) continue;
        for (int i = 0; i < n; i++) {
            int fd = events[i].data.fd;
            if (fd == lfd) {
                int cfd;
                while ((cfd = accept4(lfd, NULL, NULL, SOCK_NONBLOCK)) >= 0) {
                    if (cfd >= MAX_FDS) { close(cfd); continue; }
                    setsockopt(cfd, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
                    conns[cfd].open = 1;
                    if (cfd > max_fd) max_fd = cfd;
                    struct epoll_event cev = {.events = EPOLLIN, .data.fd = cfd};
                    epoll_ctl(ep, EPOLL_CTL_ADD, cfd, &cev);
                }
                continue;
            }
            if (!conns[fd].open) continue;
            if (events[i].events & EPOLLOUT) flush_out(fd);
            if (events[i].events & (EPOLLIN | EPOLLHUP | EPOLLERR)) readable(fd);
        }
    }
}
