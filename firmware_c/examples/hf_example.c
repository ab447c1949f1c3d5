/*
 * Host example: run the filter over a CSV of IMU samples and optional yaw measurements.
 *
 * Input lines (a first line starting with '#' is a header):
 *   timestamp_ns,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z[,yaw]
 * with rad/s, m/s^2 and rad; an empty or "nan" yaw means no heading measurement at that sample.
 * Output, one line per sample: timestamp_ns,q0,q1,q2,q3,roll,pitch,yaw,status
 * (status: the first non-OK status of that sample's calls, 0 when all succeeded).
 *
 * Usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [FILE]   (default: stdin and
 * the library's default settings; sigmas as in HfSettings).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hf_ekf.h"

#ifdef HF_DOUBLE
#define parse_real strtod
#else
#define parse_real strtof
#endif

/* Parse one comma-separated field; returns 0 when the field is empty or not a number. */
static int next_field(char **cursor, hf_real *value)
{
    char *end;
    char *field = *cursor;
    char *comma = strchr(field, ',');
    if (comma != NULL) {
        *comma = '\0';
        *cursor = comma + 1;
    } else {
        *cursor = field + strlen(field);
    }
    *value = parse_real(field, &end);
    return end != field;
}

int main(int argc, char **argv)
{
    char line[512];
    FILE *in = stdin;
    HfEkf ekf;
    HfSettings settings = hf_default_settings;
    long long t_prev = 0;
    unsigned long line_no = 0;
    int started = 0, arg;
    for (arg = 1; arg < argc; ++arg) {
        hf_real *target = NULL;
        if (strcmp(argv[arg], "-g") == 0) {
            target = &settings.gyro_sigma;
        } else if (strcmp(argv[arg], "-a") == 0) {
            target = &settings.accel_sigma;
        } else if (strcmp(argv[arg], "-h") == 0) {
            target = &settings.heading_sigma;
        } else if (in == stdin) {
            in = fopen(argv[arg], "r");
            if (in == NULL) {
                fprintf(stderr, "hf_example: cannot open %s\n", argv[arg]);
                return 1;
            }
            continue;
        }
        if (target == NULL || ++arg >= argc) {
            fprintf(stderr, "usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [FILE]\n");
            return 2;
        }
        *target = parse_real(argv[arg], NULL);
    }
    if (hf_setup(&ekf, &settings) != HF_OK) {
        fprintf(stderr, "hf_example: invalid settings\n");
        return 2;
    }
    printf("#timestamp [ns],q0,q1,q2,q3,roll [rad],pitch [rad],yaw [rad],status\n");
    while (fgets(line, sizeof line, in) != NULL) {
        char *cursor = line;
        char *end;
        hf_real gyro[3], acc[3], yaw, q[4], rpy[3];
        long long t;
        int i, status = HF_OK, s, has_yaw;
        ++line_no;
        if (line[0] == '#' || line[0] == '\n') {
            continue;
        }
        t = strtoll(cursor, &end, 10);
        if (end == cursor || *end != ',') {
            fprintf(stderr, "hf_example: line %lu: bad timestamp\n", line_no);
            return 1;
        }
        cursor = end + 1;
        for (i = 0; i < 3; ++i) {
            if (!next_field(&cursor, &gyro[i])) {
                fprintf(stderr, "hf_example: line %lu: bad gyro value\n", line_no);
                return 1;
            }
        }
        for (i = 0; i < 3; ++i) {
            if (!next_field(&cursor, &acc[i])) {
                fprintf(stderr, "hf_example: line %lu: bad accelerometer value\n", line_no);
                return 1;
            }
        }
        has_yaw = next_field(&cursor, &yaw) && yaw == yaw; /* yaw == yaw is false for NaN */
        if (!started) {
            status = hf_init(&ekf, acc, has_yaw ? yaw : (hf_real)0);
            started = status == HF_OK;
        } else {
            status = hf_predict(&ekf, gyro, (hf_real)((double)(t - t_prev) * 1e-9));
            s = hf_update_accel(&ekf, acc);
            status = status != HF_OK ? status : s;
            if (has_yaw) {
                s = hf_update_heading(&ekf, yaw);
                status = status != HF_OK ? status : s;
            }
        }
        t_prev = t;
        hf_get_quaternion(&ekf, q);
        hf_get_euler(&ekf, rpy);
        printf("%lld,%.9f,%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,%d\n", t, (double)q[0], (double)q[1], (double)q[2],
               (double)q[3], (double)rpy[0], (double)rpy[1], (double)rpy[2], status);
    }
    if (in != stdin) {
        fclose(in);
    }
    return 0;
}
