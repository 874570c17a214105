/*
 * udp_client.c -- a plain C99 client of `palpate serve` (design.md section 10, docs/serve.md),
 * of the kind a real-time control loop embeds: it sends samples and reads the replies with a
 * timeout that never blocks the loop for longer than its period.
 *
 * Build:  gcc -std=c99 -O2 -Wall -o udp_client examples/udp_client.c -lm
 * Run:    ./udp_client [-h HOST] [-p PORT] [-r RATE] [-m M] [-t TIMEOUT_US] [-w WINDOW]
 *                      [-o REPLIES.bin] [-R RTT.bin] SAMPLES.bin
 *
 *   SAMPLES.bin  rows of 4 little-endian float64: t (s), x (m), v (m/s, NaN: server derives
 *                it), f (N); e.g. numpy: np.column_stack((t, x, v, f)).astype("<f8").tofile()
 *   -r RATE      samples per second (default 10000); 0: as fast as possible, with at most
 *                WINDOW datagrams awaiting their reply (-w, default 4)
 *   -m M         samples per datagram, 1..256 (default 1)
 *   -t US        reply timeout in microseconds (paced: at most one period; default 1000)
 *   -o FILE      write every reply (13 float64 each, in arrival order)
 *   -R FILE      write the round trip of every datagram (float64 us, NaN: no reply)
 *
 * Prints one JSON object on stdout: datagrams, samples, replies, missing, late, the
 * round-trip percentiles (microseconds), the elapsed time and samples per second.
 * Only libc (POSIX sockets, clock_gettime, select).
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <math.h>
#include <netinet/in.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/select.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#define MAX_M 256
#define REPLY_DOUBLES 13

/* -- little-endian float64 on any host ----------------------------------------------------- */
static int host_is_little(void) { const uint16_t one = 1; return *(const uint8_t *)&one == 1; }

static void put_le(double v, unsigned char *p)
{
    uint64_t u;
    memcpy(&u, &v, 8);
    for (int i = 0; i < 8; i++) p[i] = (unsigned char)(u >> (8 * i));
}

static double get_le(const unsigned char *p)
{
    uint64_t u = 0;
    double v;
    for (int i = 0; i < 8; i++) u |= (uint64_t)p[i] << (8 * i);
    memcpy(&v, &u, 8);
    return v;
}

static int64_t now_ns(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (int64_t)ts.tv_sec * 1000000000LL + ts.tv_nsec;
}

/* Wait at most `wait_ns` for the socket to be readable (0: just check). */
static int readable(int fd, int64_t wait_ns)
{
    fd_set set;
    struct timeval tv;
    if (wait_ns < 0) wait_ns = 0;
    FD_ZERO(&set);
    FD_SET(fd, &set);
    tv.tv_sec = (time_t)(wait_ns / 1000000000LL);
    tv.tv_usec = (long)((wait_ns % 1000000000LL) / 1000);
    return select(fd + 1, &set, NULL, NULL, &tv) > 0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return (x > y) - (x < y);
}

static double percentile(const double *sorted, long n, double q)
{
    if (n == 0) return NAN;
    long i = (long)ceil(q * (double)n) - 1;
    if (i < 0) i = 0;
    if (i >= n) i = n - 1;
    return sorted[i];
}

static void json_number(const char *name, double v, const char *sep)
{
    if (isnan(v)) printf("\"%s\": null%s", name, sep);
    else printf("\"%s\": %.3f%s", name, v, sep);
}

struct client {
    int fd;
    long ndgram;
    int64_t *sent_ns;        /* send time of each datagram */
    double *rtt_us;          /* round trip of each datagram, NaN until its reply */
    int64_t timeout_ns;
    long replies, late;
    FILE *out;
};

/* Read every reply already queued; returns 1 if the reply to `want` was among them. */
static int drain(struct client *c, long want)
{
    unsigned char buf[2048];
    int got = 0;
    for (;;) {
        ssize_t n = recv(c->fd, buf, sizeof buf, MSG_DONTWAIT);
        if (n < 0) break;
        if (n != 8 * REPLY_DOUBLES) continue;
        int64_t t = now_ns();
        double seqd = get_le(buf + 8);
        if (!(seqd >= 0) || seqd >= (double)c->ndgram) continue;
        long seq = (long)seqd;
        if (isnan(c->rtt_us[seq])) {
            int64_t rtt = t - c->sent_ns[seq];
            c->rtt_us[seq] = (double)rtt / 1e3;
            c->replies++;
            if (rtt > c->timeout_ns) c->late++;
        }
        if (c->out) fwrite(buf, 1, (size_t)n, c->out);
        if (seq == want) got = 1;
    }
    return got;
}

static void usage(void)
{
    fprintf(stderr, "usage: udp_client [-h HOST] [-p PORT] [-r RATE] [-m M] [-t TIMEOUT_US] "
                    "[-w WINDOW] [-o REPLIES.bin] [-R RTT.bin] SAMPLES.bin\n");
    exit(2);
}

int main(int argc, char **argv)
{
    const char *host = "127.0.0.1", *in_path = NULL, *out_path = NULL, *rtt_path = NULL;
    int port = 47800, m = 1, window = 4;
    double rate = 10000.0, timeout_us = 1000.0;
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i];
        if (a[0] == '-' && a[1] && !a[2] && i + 1 < argc) {
            const char *v = argv[++i];
            switch (a[1]) {
            case 'h': host = v; break;
            case 'p': port = atoi(v); break;
            case 'r': rate = atof(v); break;
            case 'm': m = atoi(v); break;
            case 't': timeout_us = atof(v); break;
            case 'w': window = atoi(v); break;
            case 'o': out_path = v; break;
            case 'R': rtt_path = v; break;
            default: usage();
            }
        } else if (!in_path) {
            in_path = a;
        } else {
            usage();
        }
    }
    if (!in_path || m < 1 || m > MAX_M || rate < 0 || timeout_us <= 0 || window < 1) usage();

    /* samples */
    FILE *f = fopen(in_path, "rb");
    if (!f) { fprintf(stderr, "udp_client: %s: %s\n", in_path, strerror(errno)); return 2; }
    fseek(f, 0, SEEK_END);
    long bytes = ftell(f);
    fseek(f, 0, SEEK_SET);
    long nsamples = bytes / 32;
    if (nsamples < 1 || bytes % 32) {
        fprintf(stderr, "udp_client: %s: expected rows of 4 float64, got %ld bytes\n", in_path,
                bytes);
        return 2;
    }
    unsigned char *samples = malloc((size_t)bytes);
    if (!samples || fread(samples, 1, (size_t)bytes, f) != (size_t)bytes) {
        fprintf(stderr, "udp_client: %s: read error\n", in_path);
        return 2;
    }
    fclose(f);
    (void)host_is_little; /* the file and the wire are both little-endian: copied as bytes */

    /* socket: connected, so that replies come only from the server */
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons((uint16_t)port);
    if (inet_pton(AF_INET, host, &sa.sin_addr) != 1) {
        fprintf(stderr, "udp_client: bad IPv4 address %s\n", host);
        return 2;
    }
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    if (fd < 0 || connect(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        fprintf(stderr, "udp_client: socket: %s\n", strerror(errno));
        return 2;
    }
    int rcv = 1 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof rcv);

    struct client c;
    memset(&c, 0, sizeof c);
    c.fd = fd;
    c.ndgram = (nsamples + m - 1) / m;
    c.sent_ns = calloc((size_t)c.ndgram, sizeof *c.sent_ns);
    c.rtt_us = malloc((size_t)c.ndgram * sizeof *c.rtt_us);
    c.timeout_ns = (int64_t)(timeout_us * 1e3);
    if (!c.sent_ns || !c.rtt_us) { fprintf(stderr, "udp_client: out of memory\n"); return 2; }
    for (long k = 0; k < c.ndgram; k++) c.rtt_us[k] = NAN;
    if (out_path) {
        c.out = fopen(out_path, "wb");
        if (!c.out) {
            fprintf(stderr, "udp_client: %s: %s\n", out_path, strerror(errno));
            return 2;
        }
    }

    unsigned char dgram[8 * (2 + 4 * MAX_M)];
    put_le(1.0, dgram);
    int64_t period = rate > 0 ? (int64_t)(1e9 * m / rate) : 0;
    int64_t start = now_ns();
    long inflight_base = 0;   /* datagrams before this one have been answered or given up */
    for (long k = 0; k < c.ndgram; k++) {
        long first = k * m, cnt = (first + m <= nsamples) ? m : nsamples - first;
        int64_t deadline = start + k * period;
        if (period > 0) {
            /* between sends: read replies, never past the next send time */
            for (;;) {
                int64_t t = now_ns();
                if (t >= deadline) break;
                if (readable(fd, deadline - t)) drain(&c, -1);
            }
        } else {
            /* unpaced: keep at most `window` datagrams awaiting their reply */
            while (k - inflight_base >= window) {
                while (inflight_base < k && !isnan(c.rtt_us[inflight_base])) inflight_base++;
                if (k - inflight_base < window) break;
                int64_t waited = now_ns() - c.sent_ns[inflight_base];
                if (waited >= c.timeout_ns) { inflight_base++; continue; }  /* given up */
                if (readable(fd, c.timeout_ns - waited)) drain(&c, -1);
            }
        }
        put_le((double)k, dgram + 8);
        memcpy(dgram + 16, samples + 32 * first, (size_t)(32 * cnt));
        c.sent_ns[k] = now_ns();
        if (send(fd, dgram, (size_t)(8 * (2 + 4 * cnt)), 0) < 0 && errno != ECONNREFUSED) {
            fprintf(stderr, "udp_client: send: %s\n", strerror(errno));
            return 1;
        }
        if (period > 0) {
            /* wait for this reply at most the timeout, and never past the next send time */
            int64_t limit = c.sent_ns[k] + c.timeout_ns;
            if (limit > deadline + period) limit = deadline + period;
            for (;;) {
                int64_t t = now_ns();
                if (t >= limit) break;
                if (readable(fd, limit - t) && drain(&c, k)) break;
            }
        } else {
            drain(&c, -1);
        }
    }
    /* last replies: wait at most the timeout (and 10 ms) after the last send */
    int64_t end = now_ns() + (c.timeout_ns > 10000000 ? c.timeout_ns : 10000000);
    while (c.replies < c.ndgram) {
        int64_t t = now_ns();
        if (t >= end) break;
        if (readable(fd, end - t)) drain(&c, -1);
    }
    double elapsed = (double)(now_ns() - start) / 1e9;
    if (c.out) fclose(c.out);
    if (rtt_path) {
        FILE *rf = fopen(rtt_path, "wb");
        if (!rf || fwrite(c.rtt_us, sizeof *c.rtt_us, (size_t)c.ndgram, rf) != (size_t)c.ndgram) {
            fprintf(stderr, "udp_client: %s: %s\n", rtt_path, strerror(errno));
            return 2;
        }
        fclose(rf);
    }

    /* statistics */
    double *r = malloc((size_t)c.ndgram * sizeof *r);
    long nr = 0;
    double sum = 0;
    for (long k = 0; k < c.ndgram; k++)
        if (!isnan(c.rtt_us[k])) { r[nr++] = c.rtt_us[k]; sum += c.rtt_us[k]; }
    qsort(r, (size_t)nr, sizeof *r, cmp_double);
    printf("{\"datagrams\": %ld, \"samples\": %ld, \"replies\": %ld, \"missing\": %ld, "
           "\"late\": %ld, \"rtt_us\": {", c.ndgram, nsamples, c.replies, c.ndgram - c.replies,
           c.late);
    json_number("p50", percentile(r, nr, 0.5), ", ");
    json_number("p99", percentile(r, nr, 0.99), ", ");
    json_number("p99.9", percentile(r, nr, 0.999), ", ");
    json_number("max", nr ? r[nr - 1] : NAN, ", ");
    json_number("mean", nr ? sum / nr : NAN, "}, ");
    printf("\"elapsed_s\": %.6f, \"samples_per_s\": %.1f}\n", elapsed, nsamples / elapsed);
    free(r);
    free(samples);
    free(c.sent_ns);
    free(c.rtt_us);
    close(fd);
    return 0;
}
