/*
 * QEMU TCG plugin: executed guest instructions per address (a flat profile), written at exit to the file
 * out=PATH as "address count" lines (hex, decimal) for every address executed; bench/visual_profile.py maps
 * them to functions. Only the 4 MB code memory of mps2-an386 (addresses below 0x400000) is counted.
 * The declarations of the stable plugin API (QEMU 7.x, version 1): see qemu_insn_count.c.
 * Build: gcc -shared -fPIC -O2 qemu_insn_profile.c -o libinsnprofile.so
 * Run:   qemu-system-arm ... -plugin ./libinsnprofile.so,out=/tmp/profile.txt
 */
#include <inttypes.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

typedef uint64_t qemu_plugin_id_t;
struct qemu_plugin_tb;
struct qemu_plugin_insn;
enum qemu_plugin_op { QEMU_PLUGIN_INLINE_ADD_U64 };
typedef void (*tb_trans_cb)(qemu_plugin_id_t id, struct qemu_plugin_tb *tb);
typedef void (*atexit_cb)(qemu_plugin_id_t id, void *userdata);
void qemu_plugin_register_vcpu_tb_trans_cb(qemu_plugin_id_t id, tb_trans_cb cb);
size_t qemu_plugin_tb_n_insns(const struct qemu_plugin_tb *tb);
struct qemu_plugin_insn *qemu_plugin_tb_get_insn(const struct qemu_plugin_tb *tb, size_t idx);
uint64_t qemu_plugin_insn_vaddr(const struct qemu_plugin_insn *insn);
void qemu_plugin_register_vcpu_insn_exec_inline(struct qemu_plugin_insn *insn, enum qemu_plugin_op op,
                                                void *ptr, uint64_t imm);
void qemu_plugin_register_atexit_cb(qemu_plugin_id_t id, atexit_cb cb, void *userdata);

__attribute__((visibility("default"))) int qemu_plugin_version = 1;

#define CODE_BYTES 0x400000u
static uint64_t *counts; /* per halfword address: Thumb instructions are 2 or 4 bytes */
static uint64_t outside;
static char out_path[1024] = "insn_profile.txt";

static void on_translate(qemu_plugin_id_t id, struct qemu_plugin_tb *tb)
{
    size_t i, n = qemu_plugin_tb_n_insns(tb);
    (void)id;
    for (i = 0; i < n; ++i) {
        struct qemu_plugin_insn *insn = qemu_plugin_tb_get_insn(tb, i);
        const uint64_t pc = qemu_plugin_insn_vaddr(insn);
        qemu_plugin_register_vcpu_insn_exec_inline(insn, QEMU_PLUGIN_INLINE_ADD_U64,
                                                   pc < CODE_BYTES ? &counts[pc >> 1] : &outside, 1);
    }
}

static void on_plugin_exit(qemu_plugin_id_t id, void *userdata)
{
    FILE *f = fopen(out_path, "w");
    uint64_t a;
    (void)id;
    (void)userdata;
    if (f == NULL) {
        return;
    }
    for (a = 0; a < CODE_BYTES / 2; ++a) {
        if (counts[a] != 0) {
            fprintf(f, "%" PRIx64 " %" PRIu64 "\n", a << 1, counts[a]);
        }
    }
    fprintf(f, "outside %" PRIu64 "\n", outside);
    fclose(f);
}

__attribute__((visibility("default"))) int qemu_plugin_install(qemu_plugin_id_t id, const void *info,
                                                                int argc, char **argv)
{
    int i;
    (void)info;
    for (i = 0; i < argc; ++i) {
        if (strncmp(argv[i], "out=", 4) == 0) {
            snprintf(out_path, sizeof out_path, "%s", argv[i] + 4);
        }
    }
    counts = calloc(CODE_BYTES / 2, sizeof *counts);
    if (counts == NULL) {
        return -1;
    }
    qemu_plugin_register_vcpu_tb_trans_cb(id, on_translate);
    qemu_plugin_register_atexit_cb(id, on_plugin_exit, NULL);
    return 0;
}
