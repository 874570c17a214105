/*
 * udp_echo.c -- the benchmark anchor of bench_serve.py: the minimal C UDP server on the path
 * of `palpate serve`.  For every datagram of at least 16 bytes it sends back a 13-double reply
 * (version 1, the request's sequence, status 0, zeros), the same size as palpate's reply, and
 * does nothing else.  Prints "port N" on stdout once bound; SIGINT/SIGTERM stop it.
 *
 * Build:  gcc -std=c99 -O2 -Wall -o udp_echo benchmarks/udp_echo.c
 * Run:    ./udp_echo [PORT]       (default 0: any free port)
 */
#define _POSIX_C_SOURCE 200809L
#include <arpa/inet.h>
#include <errno.h>
#include <netinet/in.h>
#include <signal.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <sys/socket.h>
#include <unistd.h>

static volatile sig_atomic_t stop = 0;
static void on_signal(int sig) { (void)sig; stop = 1; }

int main(int argc, char **argv)
{
    int port = argc > 1 ? atoi(argv[1]) : 0;
    struct sigaction act;
    memset(&act, 0, sizeof act);
    act.sa_handler = on_signal;   /* no SA_RESTART: recvfrom returns EINTR */
    sigaction(SIGINT, &act, NULL);
    sigaction(SIGTERM, &act, NULL);
    int fd = socket(AF_INET, SOCK_DGRAM, 0);
    struct sockaddr_in sa;
    memset(&sa, 0, sizeof sa);
    sa.sin_family = AF_INET;
    sa.sin_port = htons((uint16_t)port);
    sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    int rcv = 4 << 20;
    setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &rcv, sizeof rcv);
    if (fd < 0 || bind(fd, (struct sockaddr *)&sa, sizeof sa) != 0) {
        fprintf(stderr, "udp_echo: bind: %s\n", strerror(errno));
        return 2;
    }
    socklen_t len = sizeof sa;
    getsockname(fd, (struct sockaddr *)&sa, &len);
    printf("port %d\n", ntohs(sa.sin_port));
    fflush(stdout);
    unsigned char buf[65536], reply[13 * 8];
    double one = 1.0;
    memset(reply, 0, sizeof reply);
    memcpy(reply, &one, 8);           /* little-endian host assumed (x86, ARM) */
    long n_dgram = 0;
    while (!stop) {
        struct sockaddr_in from;
        socklen_t flen = sizeof from;
        ssize_t n = recvfrom(fd, buf, sizeof buf, 0, (struct sockaddr *)&from, &flen);
        if (n < 0) {
            if (errno == EINTR) continue;
            break;
        }
        n_dgram++;
        if (n < 16) continue;
        memcpy(reply + 8, buf + 8, 8);  /* sequence */
        sendto(fd, reply, sizeof reply, 0, (struct sockaddr *)&from, flen);
    }
    fprintf(stderr, "udp_echo: %ld datagrams\n", n_dgram);
    close(fd);
    return 0;
}
