/* Text files line by line (rigs, routes, map_server YAML): a line longer
 * than the caller's buffer is read to its end, not left to become a line
 * of its own; bytes a text format refuses are flagged (the contract is in
 * sim.h). */
#include <stdio.h>
#include "sim.h"

long sim_read_line(FILE *fp, char *buf, size_t cap, int *flags)
{
    size_t n = 0;
    int c, more = 0, cr = 0;
    unsigned lo = 0x80, hi = 0xBF; /* the next continuation byte's range */
    *flags = 0;
    while ((c = fgetc(fp)) != EOF) {
        if (cr && c != '\n')
            *flags |= SIM_LINE_BAD;
        cr = c == '\r';
        if (c == '\n')
            break;
        if (more) {
            if ((unsigned)c < lo || (unsigned)c > hi)
                *flags |= SIM_LINE_BAD;
            more--;
            lo = 0x80;
            hi = 0xBF;
        } else if (c >= 0x80) {
            more = c >= 0xC2 && c <= 0xDF ? 1 : c >= 0xE0 && c <= 0xEF ? 2 : c >= 0xF0 && c <= 0xF4 ? 3 : 0;
            if (more == 0)
                *flags |= SIM_LINE_BAD;
            lo = c == 0xE0 ? 0xA0 : c == 0xF0 ? 0x90 : 0x80;
            hi = c == 0xED ? 0x9F : c == 0xF4 ? 0x8F : 0xBF;
        } else if ((c < 0x20 && c != '\t' && c != '\r') || c == 0x7F) {
            *flags |= SIM_LINE_BAD;
        }
        if (n + 1 < cap)
            buf[n++] = (char)c;
        else
            *flags |= SIM_LINE_LONG;
    }
    if (more || cr)   /* a sequence cut by the line's end; a CR last in the file */
        *flags |= SIM_LINE_BAD;
    buf[n] = 0;
    return c == EOF && n == 0 && !(*flags & SIM_LINE_LONG) ? -1 : (long)n;
}
