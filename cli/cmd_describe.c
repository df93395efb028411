/* cmd_describe.c — `mola describe --joints J.npy [--fps 20] [--json OUT.json]`:
 * what a motion does, in numbers (ref/eval/motion_stats.h): one summary line and
 * the table of travel, direction, turn, rise, crouch, hands and feet.
 * A check that a generated motion matches its caption without looking. */
#include <math.h>
#include <stdio.h>

#include "io/io.h"
#include "eval/motion_stats.h"
#include "io/util.h"
#include "cli.h"

/* "0.12 m above" / "0.71 m below": a height over a reference, said with its direction
 * (the JSON keeps the signed number: wrist_max_m < 0 is below the head). */
static const char *above_below(char *out, size_t n, double h)
{
    snprintf(out, n, "%.2f m %s", fabs(h), h < 0 ? "below" : "above");
    return out;
}

int cmd_describe(int argc, char **argv)
{
    const char *jpath = NULL, *json_path = NULL;
    double fps = 20;
    cli_opt opts[] = {
        { "--joints", OPT_STR, &jpath, 0, 0, 1, NULL },
        { "--fps", OPT_FLOAT, &fps, 1, 1000, 0, NULL },
        { "--json", OPT_STR, &json_path, 0, 0, 0, NULL },
    };
    if (cli_parse(argc, argv, opts, 3)) return 2;
    tensor j = { 0 };
    if (npy_read_f32(jpath, &j, 3, 4)) return 2;
    int off = j.ndim == 4 && j.shape[0] == 1;
    if (j.ndim - off != 3 || j.shape[off + 1] != 22 || j.shape[off + 2] != 3 || j.shape[off] < 1) {
        mola_error("%s: joints must be (T, 22, 3) (or (1, T, 22, 3))", jpath);
        tensor_free(&j);
        return 2;
    }
    motion_stats s;
    int rc = 2;
    if (motion_describe(&s, j.data, (int)j.shape[off], 22, fps)) goto done;
    char line[512];
    motion_stats_summary(line, sizeof line, &s);
    if (json_path) {
        mola_out o;
        if (mola_out_open(&o, json_path)) goto done;
        fprintf(o.fp,
                "{\"frames\": %d, \"seconds\": %.4f, \"travel_m\": %.4f, \"path_m\": %.4f, \"speed_mps\": %.4f, "
                "\"forward_m\": %.4f, \"sideways_m\": %.4f, \"turn_deg\": %.2f, \"rise_m\": %.4f, \"drop_m\": %.4f, "
                "\"hands_above_head_s\": %.3f, \"wrist_max_m\": %.4f, \"foot_max_m\": %.4f, \"head_drop_m\": %.4f, "
                "\"foot_max_left_m\": %.4f, \"foot_max_right_m\": %.4f, \"wrist_max_left_m\": %.4f, "
                "\"wrist_max_right_m\": %.4f, \"reach_left_m\": %.4f, \"reach_right_m\": %.4f, \"end_drop_m\": %.4f, "
                "\"summary\": \"%s\"}\n",
                s.frames, s.seconds, s.travel_m, s.path_m, s.speed_mps, s.forward_m, s.sideways_m, s.turn_deg,
                s.rise_m, s.drop_m, s.hands_above_head_s, s.wrist_max_m, s.foot_max_m, s.head_drop_m,
                s.foot_side_max_m[0], s.foot_side_max_m[1], s.wrist_side_max_m[0], s.wrist_side_max_m[1],
                s.reach_side_m[0], s.reach_side_m[1], s.end_drop_m, line);
        if (mola_out_commit(&o)) goto done;
    }
    printf("%s\n", line);
    printf("frames %d (%.1f s), travel %.2f m (forward %.2f, left %.2f), path %.2f m, speed %.2f m/s, turn %.0f deg\n",
           s.frames, s.seconds, s.travel_m, s.forward_m, s.sideways_m, s.path_m, s.speed_mps, s.turn_deg);
    char w[40], wl[40], wr[40];
    printf("pelvis rise %.2f m, drop %.2f m; head drop %.2f m; wrist max %s the head, above it %.1f s; "
           "foot max %.2f m\n",
           s.rise_m, s.drop_m, s.head_drop_m, above_below(w, sizeof w, s.wrist_max_m), s.hands_above_head_s,
           s.foot_max_m);
    printf("left / right: foot max %.2f / %.2f m, wrist max %s / %s the head, reach %.2f / %.2f m in front; "
           "pelvis at the end %.2f m below the start\n",
           s.foot_side_max_m[0], s.foot_side_max_m[1], above_below(wl, sizeof wl, s.wrist_side_max_m[0]),
           above_below(wr, sizeof wr, s.wrist_side_max_m[1]), s.reach_side_m[0], s.reach_side_m[1], s.end_drop_m);
    rc = 0;
done:
    tensor_free(&j);
    return rc;
}
