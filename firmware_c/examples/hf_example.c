/*
 * Host example: run the filter over a CSV of IMU samples and optional yaw measurements.
 *
 * Input lines (a first line starting with '#' is a header):
 *   timestamp_ns,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z[,yaw]
 * with rad/s, m/s^2 and rad; an empty or "nan" yaw means no heading measurement at that sample.
 * Output, one line per sample: timestamp_ns,q0,q1,q2,q3,roll,pitch,yaw,status
 * (status: the first non-OK status of that sample's calls, 0 when all succeeded).
 *
 * Usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [-c CAMERA_DIR] [FILE]   (default:
 * stdin and the library's default settings; sigmas as in HfSettings).
 *
 * -c CAMERA_DIR (float build): the visual yaw in C too, so the whole pipeline runs without Python. The
 * folder holds camera.txt (one line: width height fu fv cu cv model k1 k2 p1 p2 k3 and R_BS's 9 entries
 * row-major; model 0 radial-tangential, 1 equidistant) and data.csv (lines timestamp_ns[,file]: an 8-bit
 * binary PGM per frame, e.g. PNGs converted by the Python side, or no file: the frames follow each other in
 * frames.raw, width * height bytes each). Each frame is processed before the first IMU sample at or after
 * its time, and a valid visual yaw is that sample's heading (its yaw column is then ignored). The output
 * gains a column: the visual status of the frame applied at that sample (-1: none).
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hf_ekf.h"
#ifndef HF_DOUBLE
#include "hf_visual.h"
#endif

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

#ifndef HF_DOUBLE
typedef struct {
    char dir[400];
    FILE *list, *raw;
    HfVisual v;
    uint8_t *frame, *buffer;
    long long t_next;  /* next frame's time; -1 after the last */
    char file[256];
    int started;
} Camera;

static int read_camera(Camera *c, const char *dir)
{
    char path[512];
    HfCamera cam;
    FILE *f;
    size_t bytes;
    int i, ok;
    memset(c, 0, sizeof *c);
    snprintf(c->dir, sizeof c->dir, "%s", dir);
    snprintf(path, sizeof path, "%s/camera.txt", dir);
    f = fopen(path, "r");
    if (f == NULL) {
        return -1;
    }
    ok = fscanf(f, "%d %d %f %f %f %f %d", &cam.width, &cam.height, &cam.fu, &cam.fv, &cam.cu, &cam.cv,
                &cam.model) == 7;
    for (i = 0; i < 5 && ok; ++i) {
        ok = fscanf(f, "%f", &cam.dist[i]) == 1;
    }
    for (i = 0; i < 9 && ok; ++i) {
        ok = fscanf(f, "%f", &cam.R_BS[i]) == 1;
    }
    fclose(f);
    bytes = ok ? hf_visual_buffer_bytes(&hf_visual_default_settings, &cam) : 0u;
    if (bytes == 0u) {
        return -1;
    }
    c->buffer = malloc(bytes);  /* the example's choice: the library itself never allocates */
    c->frame = malloc((size_t)cam.width * (size_t)cam.height);
    snprintf(path, sizeof path, "%s/data.csv", dir);
    c->list = fopen(path, "r");
    if (c->buffer == NULL || c->frame == NULL || c->list == NULL ||
        hf_visual_setup(&c->v, NULL, &cam, c->buffer, bytes, 0.0f) != HF_VIS_OK) {
        return -1;
    }
    c->t_next = -1;
    return 0;
}

/* The next data.csv line's time and file name; t_next -1 at the end. */
static void next_frame_entry(Camera *c)
{
    char line[400], *end, *comma;
    c->t_next = -1;
    while (fgets(line, sizeof line, c->list) != NULL) {
        if (line[0] == '#' || line[0] == '\n') {
            continue;
        }
        c->t_next = strtoll(line, &end, 10);
        comma = strchr(line, ',');
        c->file[0] = '\0';
        if (comma != NULL) {
            snprintf(c->file, sizeof c->file, "%s", comma + 1);
            c->file[strcspn(c->file, "\r\n")] = '\0';
        }
        return;
    }
}

/* The frame of the current entry into c->frame; 0 on success. */
static int load_frame(Camera *c)
{
    const size_t n = (size_t)c->v.cam.width * (size_t)c->v.cam.height;
    char path[700];
    FILE *f;
    int w, h, maxval, ok;
    if (c->file[0] == '\0') {
        if (c->raw == NULL) {
            snprintf(path, sizeof path, "%s/frames.raw", c->dir);
            c->raw = fopen(path, "rb");
        }
        return c->raw != NULL && fread(c->frame, 1, n, c->raw) == n ? 0 : -1;
    }
    snprintf(path, sizeof path, "%s/%s", c->dir, c->file);
    f = fopen(path, "rb");
    if (f == NULL) {
        return -1;
    }
    ok = fscanf(f, "P5 %d %d %d", &w, &h, &maxval) == 3 && w == c->v.cam.width && h == c->v.cam.height &&
         maxval == 255 && fgetc(f) != EOF && fread(c->frame, 1, n, f) == n;
    fclose(f);
    return ok ? 0 : -1;
}

/* Process every frame up to time t; the last one's status (-1: none) and, when valid, its yaw. */
static int camera_until(Camera *c, long long t, HfEkf *ekf, hf_real *yaw)
{
    int status = -1;
    if (!c->started) {
        next_frame_entry(c);
        c->started = 1;
    }
    while (c->t_next >= 0 && c->t_next <= t) {
        float rpy[3];
        hf_get_euler(ekf, rpy);
        if (hf_visual_status_count(&c->v, HF_VIS_FIRST_FRAME) == 0u) {
            hf_visual_reset(&c->v, rpy[2]);  /* the chain starts at the filter's yaw */
        }
        status = load_frame(c) == 0 ? (int)hf_visual_process(&c->v, c->frame, c->v.cam.width, c->v.cam.height,
                                                             c->v.cam.width, rpy[2]) : HF_VIS_ERR_ARG;
        if (status == HF_VIS_OK) {
            *yaw = hf_visual_yaw(&c->v);
        }
        next_frame_entry(c);
    }
    return status;
}
#endif

/* Options into settings, the input file and (float build) the camera; 0, or the exit code. */
static int parse_args(int argc, char **argv, HfSettings *settings, FILE **in, int *with_camera, void *camera)
{
    int arg;
    *with_camera = 0;
    for (arg = 1; arg < argc; ++arg) {
        hf_real *target = NULL;
#ifndef HF_DOUBLE
        if (strcmp(argv[arg], "-c") == 0 && arg + 1 < argc) {
            if (read_camera((Camera *)camera, argv[++arg]) != 0) {
                fprintf(stderr, "hf_example: cannot read the camera folder %s\n", argv[arg]);
                return 1;
            }
            *with_camera = 1;
            continue;
        }
#else
        (void)camera;
#endif
        if (strcmp(argv[arg], "-g") == 0) {
            target = &settings->gyro_sigma;
        } else if (strcmp(argv[arg], "-a") == 0) {
            target = &settings->accel_sigma;
        } else if (strcmp(argv[arg], "-h") == 0) {
            target = &settings->heading_sigma;
        } else if (*in == stdin) {
            *in = fopen(argv[arg], "r");
            if (*in == NULL) {
                fprintf(stderr, "hf_example: cannot open %s\n", argv[arg]);
                return 1;
            }
            continue;
        }
        if (target == NULL || ++arg >= argc) {
            fprintf(stderr, "usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] "
                            "[-c CAMERA_DIR] [FILE]\n");
            return 2;
        }
        *target = parse_real(argv[arg], NULL);
    }
    return 0;
}

/* One input line: -1 (reported) if malformed, else whether it has a yaw. */
static int parse_sample(char *line, unsigned long line_no, long long *t, hf_real gyro[3], hf_real acc[3],
                        hf_real *yaw)
{
    char *cursor = line, *end;
    int i;
    *t = strtoll(cursor, &end, 10);
    if (end == cursor || *end != ',') {
        fprintf(stderr, "hf_example: line %lu: bad timestamp\n", line_no);
        return -1;
    }
    cursor = end + 1;
    for (i = 0; i < 6; ++i) {
        if (!next_field(&cursor, i < 3 ? &gyro[i] : &acc[i - 3])) {
            fprintf(stderr, "hf_example: line %lu: bad %s value\n", line_no, i < 3 ? "gyro" : "accelerometer");
            return -1;
        }
    }
    return next_field(&cursor, yaw) && *yaw == *yaw; /* yaw == yaw is false for NaN */
}

/* The filter's calls for one sample; the first non-OK status. */
static int filter_step(HfEkf *ekf, int *started, const hf_real gyro[3], const hf_real acc[3], hf_real dt,
                       int has_yaw, hf_real yaw)
{
    int status, s;
    if (!*started) {
        status = hf_init(ekf, acc, has_yaw ? yaw : (hf_real)0);
        *started = status == HF_OK;
        return status;
    }
    status = hf_predict(ekf, gyro, dt);
    s = hf_update_accel(ekf, acc);
    status = status != HF_OK ? status : s;
    if (has_yaw) {
        s = hf_update_heading(ekf, yaw);
        status = status != HF_OK ? status : s;
    }
    return status;
}

int main(int argc, char **argv)
{
    char line[512];
    FILE *in = stdin;
    HfEkf ekf;
    HfSettings settings = hf_default_settings;
    long long t, t_prev = 0;
    unsigned long line_no = 0;
    int started = 0, with_camera, code;
#ifndef HF_DOUBLE
    static Camera camera;
    code = parse_args(argc, argv, &settings, &in, &with_camera, &camera);
#else
    code = parse_args(argc, argv, &settings, &in, &with_camera, NULL);
#endif
    if (code != 0) {
        return code;
    }
    if (hf_setup(&ekf, &settings) != HF_OK) {
        fprintf(stderr, "hf_example: invalid settings\n");
        return 2;
    }
    printf("#timestamp [ns],q0,q1,q2,q3,roll [rad],pitch [rad],yaw [rad],status%s\n",
           with_camera ? ",visual_status" : "");
    while (fgets(line, sizeof line, in) != NULL) {
        hf_real gyro[3], acc[3], yaw, q[4], rpy[3];
        int status, has_yaw, visual = -1;
        ++line_no;
        if (line[0] == '#' || line[0] == '\n') {
            continue;
        }
        has_yaw = parse_sample(line, line_no, &t, gyro, acc, &yaw);
        if (has_yaw < 0) {
            return 1;
        }
#ifndef HF_DOUBLE
        if (with_camera) {
            visual = started ? camera_until(&camera, t, &ekf, &yaw) : -1;
            has_yaw = visual == HF_VIS_OK;
        }
#endif
        status = filter_step(&ekf, &started, gyro, acc, (hf_real)((double)(t - t_prev) * 1e-9), has_yaw, yaw);
        t_prev = t;
        hf_get_quaternion(&ekf, q);
        hf_get_euler(&ekf, rpy);
        printf("%lld,%.9f,%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,%d", t, (double)q[0], (double)q[1], (double)q[2],
               (double)q[3], (double)rpy[0], (double)rpy[1], (double)rpy[2], status);
        if (with_camera) {
            printf(",%d", visual);
        }
        printf("\n");
    }
    if (in != stdin) {
        fclose(in);
    }
    return 0;
}
