/*
 * Host example: run the filter over a CSV of IMU samples and optional yaw measurements.
 *
 * Input lines (a first line starting with '#' is a header):
 *   timestamp_ns,gyro_x,gyro_y,gyro_z,acc_x,acc_y,acc_z[,yaw]
 * with rad/s, m/s^2 and rad; an empty or "nan" yaw means no heading measurement at that sample.
 * Output, one line per sample: timestamp_ns,q0,q1,q2,q3,roll,pitch,yaw,status
 * (status: the first non-OK status of that sample's calls, 0 when all succeeded).
 *
 * Usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [-c CAMERA_DIR [-v paper|improved]]
 * [FILE]   (default: stdin and the library's default settings; sigmas as in HfEkfSettings). --help, or -h with
 * no value after it, prints the options and exits 0; an unknown option or a value that is not a number is
 * named on stderr, exit 2.
 *
 * -c CAMERA_DIR (float build): the visual yaw in C too, so the whole pipeline runs without Python. The
 * folder holds camera.txt (one line: width height fu fv cu cv model k1 k2 p1 p2 k3, R_BS's 9 entries
 * row-major and optionally the rolling shutter's readout in frame intervals, else 0; model 0
 * radial-tangential, 1 equidistant) and data.csv (lines timestamp_ns[,file]: an 8-bit
 * binary PGM per frame, or no file: the frames follow each other in frames.raw, width * height bytes each);
 * `hoverfuse export-c-input SEQ DIR [--raw]` writes such a folder, and DIR/imu.csv, from a sequence. A valid
 * visual yaw is a heading update (the yaw column is then
 * ignored). The output gains a column: the visual status of the last frame at that sample (-1: none).
 * -v: the visual mode, "paper" (hf_visual.h, Algorithm 1; the default) or "improved" (hf_keyframe.h: levelled
 * keyframes, fused with their own sigma).
 *
 * The frames are interleaved as `hoverfuse run` interleaves them (pyref/app/fusion.py), so both give the
 * same estimates: a frame inside (t_prev, t) is measured, then the prediction is split at its time and its
 * yaw fused there; a frame at t is measured after the sample's accelerometer update. The visual chain starts
 * at the filter's yaw, that yaw is the fallback when the chain breaks, and the improved mode is levelled and
 * predicted with the filter's attitude once the filter is initialized.
 */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "hf_ekf.h"
#ifndef HF_DOUBLE
#include "hf_keyframe.h"
#include "hf_visual.h"
#endif

#ifdef HF_DOUBLE
#define parse_real strtod
#else
#define parse_real strtof
#endif

/* The filter and its time: the state is at t_state (ns) once started. */
typedef struct {
    HfEkf ekf;
    int started;
    long long t_state;
    int status;  /* the first non-OK status of the current sample's calls */
} Filter;

static void keep_status(Filter *f, int status)
{
    if (f->status == HF_OK) {
        f->status = status;
    }
}

static hf_real seconds(long long ns) { return (hf_real)((double)ns * 1e-9); }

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
    int improved;     /* -v improved: the keyframe tracker k, else the paper mode v */
    HfCamera cam;
    float readout_frames; /* camera.txt's optional last value: improved mode undoes the rows' skew */
    HfVisual v;
    HfKeyframe k;
    uint8_t *frame, *buffer;
    long long t_next; /* next frame's time; -1 after the last */
    char file[256];
    unsigned long seen;
} Camera;

/* camera.txt: 0 on success (a readout that is there but not a number is an error). */
static int read_intrinsics(const char *dir, HfCamera *cam, float *readout_frames)
{
    char path[512];
    FILE *f;
    int i, ok;
    snprintf(path, sizeof path, "%s/camera.txt", dir);
    f = fopen(path, "r");
    if (f == NULL) {
        return -1;
    }
    ok = fscanf(f, "%d %d %f %f %f %f %d", &cam->width, &cam->height, &cam->fu, &cam->fv, &cam->cu, &cam->cv,
                &cam->model) == 7;
    for (i = 0; i < 5 && ok; ++i) {
        ok = fscanf(f, "%f", &cam->dist[i]) == 1;
    }
    for (i = 0; i < 9 && ok; ++i) {
        ok = fscanf(f, "%f", &cam->R_BS[i]) == 1;
    }
    *readout_frames = 0.0f;
    if (ok && fscanf(f, "%f", readout_frames) == 0) {
        ok = 0;
    }
    fclose(f);
    return ok ? 0 : -1;
}

/* The mode's buffer and setup with its default settings: 0 on success. */
static int setup_visual(Camera *c)
{
    const size_t bytes = c->improved ? hf_keyframe_buffer_bytes(&hf_keyframe_default_settings, &c->cam)
                                     : hf_visual_buffer_bytes(&hf_visual_default_settings, &c->cam);
    c->buffer = bytes > 0u ? malloc(bytes) : NULL;  /* the example's choice: the library never allocates */
    if (c->buffer == NULL) {
        return -1;
    }
    if (c->improved) {
        HfKeyframeSettings s = hf_keyframe_default_settings;
        s.readout_frames = c->readout_frames;
        return hf_keyframe_setup(&c->k, &s, &c->cam, c->buffer, bytes, 0.0f) == HF_VISUAL_OK ? 0 : -1;
    }
    return hf_visual_setup(&c->v, NULL, &c->cam, c->buffer, bytes, 0.0f) == HF_VISUAL_OK ? 0 : -1;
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

static int read_camera(Camera *c, const char *dir, int improved)
{
    char path[512];
    memset(c, 0, sizeof *c);
    snprintf(c->dir, sizeof c->dir, "%s", dir);
    c->improved = improved;
    if (read_intrinsics(dir, &c->cam, &c->readout_frames) != 0 || setup_visual(c) != 0) {
        return -1;
    }
    c->frame = malloc((size_t)c->cam.width * (size_t)c->cam.height);
    snprintf(path, sizeof path, "%s/data.csv", dir);
    c->list = fopen(path, "r");
    if (c->frame == NULL || c->list == NULL) {
        return -1;
    }
    next_frame_entry(c);
    return 0;
}

/* The frame of the current entry into c->frame; 0 on success. */
static int load_frame(Camera *c)
{
    const size_t n = (size_t)c->cam.width * (size_t)c->cam.height;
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
    ok = fscanf(f, "P5 %d %d %d", &w, &h, &maxval) == 3 && w == c->cam.width && h == c->cam.height &&
         maxval == 255 && fgetc(f) != EOF && fread(c->frame, 1, n, f) == n;
    fclose(f);
    return ok ? 0 : -1;
}

/* The loaded frame's visual status; yaw and sigma (NaN: use the filter's heading sigma) when valid. */
static int measure(Camera *c, const Filter *f, float *yaw, float *sigma)
{
    float q[4], rpy[3] = {0.0f, 0.0f, 0.0f};  /* before the filter starts: level, yaw 0 */
    const int w = c->cam.width, h = c->cam.height;
    int st;
    if (f->started) {
        hf_ekf_get_quaternion(&f->ekf, q);
        hf_ekf_get_euler(&f->ekf, rpy);
    }
    if (c->seen++ == 0u) {  /* the chain starts at the filter's yaw */
        hf_keyframe_reset(&c->k, rpy[2]);
        hf_visual_reset(&c->v, rpy[2]);
    }
    if (c->improved) {
        st = (int)hf_keyframe_process(&c->k, c->frame, w, h, w, f->started ? q : NULL, NULL, rpy[2]);
        (void)hf_keyframe_get_yaw(&c->k, yaw);
        (void)hf_keyframe_get_sigma(&c->k, sigma);
    } else {
        st = (int)hf_visual_process(&c->v, c->frame, w, h, w, rpy[2]);
        (void)hf_visual_get_yaw(&c->v, yaw);
        (void)hf_visual_get_sigma(&c->v, sigma);
    }
    return st;
}

/* The current entry's frame, inside the sample of rate gyro: measured, then fused at its own time. */
static int camera_frame(Camera *c, Filter *f, const float gyro[3])
{
    const long long t_f = c->t_next;
    float yaw = 0.0f, sigma = 0.0f;
    const int st = load_frame(c) == 0 ? measure(c, f, &yaw, &sigma) : HF_VISUAL_ERR_ARG;
    if (!f->started || t_f < f->t_state) {  /* before the filter's time: measured, not fused */
        return st;
    }
    if (t_f > f->t_state) {  /* split the sample's prediction at the frame */
        keep_status(f, hf_ekf_predict(&f->ekf, gyro, seconds(t_f - f->t_state)));
        f->t_state = t_f;
    }
    if (st == HF_VISUAL_OK) {
        keep_status(f, sigma == sigma ? (int)hf_ekf_update_heading_sigma(&f->ekf, yaw, sigma)  /* NaN != NaN */
                                      : (int)hf_ekf_update_heading(&f->ekf, yaw));
    }
    return st;
}

/* Every frame before t (at_t: and at t); the last one's status, -1 if none. */
static int camera_until(Camera *c, Filter *f, long long t, int at_t, const float gyro[3])
{
    int status = -1;
    while (c->t_next >= 0 && (c->t_next < t || (at_t && c->t_next == t))) {
        status = camera_frame(c, f, gyro);
        next_frame_entry(c);
    }
    return status;
}
#endif

#define USAGE "usage: hf_example [-g gyro_sigma] [-a accel_sigma] [-h heading_sigma] [-c CAMERA_DIR [-v paper|improved]] [FILE]\n"
#define HELP_SHOWN (-1) /* parse_args: --help printed, exit 0 */

static int usage(void)
{
    fprintf(stderr, USAGE "(hf_example --help for the options)\n");
    return 2;
}

static int help(void)
{
    printf(USAGE
           "Runs the filter over FILE (default stdin), lines timestamp_ns,gx,gy,gz,ax,ay,az[,yaw] (rad/s, m/s^2,\n"
           "rad; a '#' line is a header), and prints timestamp_ns,q0,q1,q2,q3,roll,pitch,yaw,status per line.\n"
           "  -g, -a, -h SIGMA  gyro, accelerometer and heading noise (default: HfEkfSettings' defaults)\n"
           "  -c CAMERA_DIR     the visual yaw in C as well (float build): camera.txt, data.csv and the frames;\n"
           "                    `hoverfuse export-c-input SEQ DIR` writes such a folder from a sequence\n"
           "  -v paper|improved the visual mode (default paper)\n"
           "  -h (alone), --help  this text\n");
    return HELP_SHOWN;
}

/* A number option's value into *target: 0, or the exit code after naming the problem. */
static int option_value(const char *option, const char *text, hf_real *target)
{
    char *end;
    if (text == NULL) {
        fprintf(stderr, "hf_example: %s needs a value\n", option);
        return usage();
    }
    *target = parse_real(text, &end);
    if (end == text || *end != '\0') {
        fprintf(stderr, "hf_example: %s takes a number, not '%s'\n", option, text);
        return usage();
    }
    return 0;
}

/* -c DIR and -v MODE (float build; the double build names them as unavailable): 0, or the exit code. */
static int camera_option(const char *option, const char *value, const char **camera_dir, int *improved)
{
#ifndef HF_DOUBLE
    if (value == NULL) {
        fprintf(stderr, "hf_example: %s needs a value\n", option);
        return usage();
    }
    if (option[1] == 'c') {
        *camera_dir = value;
    } else if (strcmp(value, "paper") == 0 || strcmp(value, "improved") == 0) {
        *improved = value[0] == 'i';
    } else {
        fprintf(stderr, "hf_example: -v takes paper or improved, not '%s'\n", value);
        return usage();
    }
    return 0;
#else
    (void)value;
    (void)camera_dir;
    (void)improved;
    fprintf(stderr, "hf_example: %s needs the float build (the visual yaw is float only)\n", option);
    return 2;
#endif
}

/* The input file (one; "-" is stdin): 0, or the exit code. */
static int open_input(const char *name, FILE **in, int *have_file)
{
    if (*have_file) {
        fprintf(stderr, "hf_example: one input file only, '%s' is a second\n", name);
        return usage();
    }
    *have_file = 1;
    if (strcmp(name, "-") == 0) {
        return 0;
    }
    *in = fopen(name, "r");
    if (*in == NULL) {
        fprintf(stderr, "hf_example: cannot open %s\n", name);
        return 1;
    }
    return 0;
}

/* Options into settings, the input file, the camera folder (NULL: none) and the visual mode; 0, HELP_SHOWN,
 * or the exit code. -h is the heading sigma when a value follows, else (the last argument) the help. */
static int parse_args(int argc, char **argv, HfEkfSettings *settings, FILE **in, const char **camera_dir,
                      int *improved)
{
    int arg, code = 0, have_file = 0;
    for (arg = 1; arg < argc && code == 0; ++arg) {
        const char *a = argv[arg], *value = arg + 1 < argc ? argv[arg + 1] : NULL;
        if (strcmp(a, "--help") == 0 || (strcmp(a, "-h") == 0 && value == NULL)) {
            return help();
        } else if (strcmp(a, "-g") == 0 || strcmp(a, "-a") == 0 || strcmp(a, "-h") == 0) {
            code = option_value(a, value, a[1] == 'g'   ? &settings->gyro_sigma
                                          : a[1] == 'a' ? &settings->accel_sigma
                                                        : &settings->heading_sigma);
            arg += value != NULL;
        } else if (strcmp(a, "-c") == 0 || strcmp(a, "-v") == 0) {
            code = camera_option(a, value, camera_dir, improved);
            arg += value != NULL;
        } else if (a[0] == '-' && a[1] != '\0') {
            fprintf(stderr, "hf_example: unknown option %s\n", a);
            code = usage();
        } else {
            code = open_input(a, in, &have_file);
        }
    }
    return code;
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

/* The first sample's hf_ekf_init (the yaw column, if any, as the initial yaw); retried until it succeeds. */
static void filter_init(Filter *f, const hf_real acc[3], long long t, int has_yaw, hf_real yaw)
{
    const int status = hf_ekf_init(&f->ekf, acc, has_yaw ? yaw : (hf_real)0);
    keep_status(f, status);
    f->started = status == HF_OK;
    f->t_state = t;
}

/* A later sample: the prediction from the filter's time (a frame may have split it), the accelerometer
 * update, and the yaw column's heading update if any. */
static void filter_step(Filter *f, const hf_real gyro[3], const hf_real acc[3], long long t, int has_yaw,
                        hf_real yaw)
{
    keep_status(f, hf_ekf_predict(&f->ekf, gyro, seconds(t - f->t_state)));
    f->t_state = t;
    keep_status(f, hf_ekf_update_accel(&f->ekf, acc));
    if (has_yaw) {
        keep_status(f, hf_ekf_update_heading(&f->ekf, yaw));
    }
}

static void print_estimate(const Filter *f, long long t, int with_camera, int visual)
{
    hf_real q[4], rpy[3];
    hf_ekf_get_quaternion(&f->ekf, q);
    hf_ekf_get_euler(&f->ekf, rpy);
    printf("%lld,%.9f,%.9f,%.9f,%.9f,%.6f,%.6f,%.6f,%d", t, (double)q[0], (double)q[1], (double)q[2],
           (double)q[3], (double)rpy[0], (double)rpy[1], (double)rpy[2], f->status);
    if (with_camera) {
        printf(",%d", visual);
    }
    printf("\n");
}

int main(int argc, char **argv)
{
    char line[512];
    FILE *in = stdin;
    static Filter f;
    HfEkfSettings settings = hf_ekf_default_settings;
    const char *camera_dir = NULL;
    unsigned long line_no = 0;
    int improved = 0, code;
#ifndef HF_DOUBLE
    static Camera camera;
#endif
    code = parse_args(argc, argv, &settings, &in, &camera_dir, &improved);
    if (code != 0) {
        return code == HELP_SHOWN ? 0 : code;
    }
#ifndef HF_DOUBLE
    if (camera_dir != NULL && read_camera(&camera, camera_dir, improved) != 0) {
        fprintf(stderr, "hf_example: cannot read the camera folder %s\n", camera_dir);
        return 1;
    }
#endif
    if (hf_ekf_setup(&f.ekf, &settings) != HF_OK) {
        fprintf(stderr, "hf_example: invalid settings\n");
        return 2;
    }
    printf("#timestamp [ns],q0,q1,q2,q3,roll [rad],pitch [rad],yaw [rad],status%s\n",
           camera_dir != NULL ? ",visual_status" : "");
    while (fgets(line, sizeof line, in) != NULL) {
        hf_real gyro[3], acc[3], yaw;
        long long t;
        int has_yaw, visual = -1;
        ++line_no;
        if (line[0] == '#' || line[0] == '\n') {
            continue;
        }
        has_yaw = parse_sample(line, line_no, &t, gyro, acc, &yaw);
        if (has_yaw < 0) {
            return 1;
        }
        has_yaw = has_yaw && camera_dir == NULL;  /* with a camera, its visual yaw is the heading */
        f.status = HF_OK;
        if (!f.started) {
            filter_init(&f, acc, t, has_yaw, yaw);
        }
#ifndef HF_DOUBLE
        if (camera_dir != NULL) {
            visual = camera_until(&camera, &f, t, 0, gyro);
        }
#endif
        if (f.started && t > f.t_state) {
            filter_step(&f, gyro, acc, t, has_yaw, yaw);
        }
#ifndef HF_DOUBLE
        if (camera_dir != NULL) {
            const int at_t = camera_until(&camera, &f, t, 1, gyro);
            visual = at_t >= 0 ? at_t : visual;
        }
#endif
        print_estimate(&f, t, camera_dir != NULL, visual);
    }
    if (in != stdin) {
        fclose(in);
    }
    return 0;
}
