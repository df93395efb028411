/* motion_stats.h — a few plain numbers that say what a motion does, so a
 * reader (and a script) can check that a generated motion matches its
 * caption without looking at it: how far and which way the body travelled,
 * how much it turned, how high it jumped, how low it crouched, where the
 * hands and feet went.  `mola describe` prints them (doc/results.md uses
 * them for the caption gallery).
 *
 * Joints (T, J, 3) in metres, y up, J = 22 (T2M / SMPL order: 0 pelvis,
 * 1/2 left/right hip, 10/11 left/right foot, 15 head, 16/17 shoulders,
 * 20/21 wrists), frames at fps (20 for HumanML3D).  The facing direction is
 * the HumanML3D one: forward = up x (across), across = (right hip - left hip)
 * + (right shoulder - left shoulder), so a body facing +z has its left hip
 * at +x and a turn to the left increases the yaw atan2(f_x, f_z).
 */
#ifndef MOLA_MOTION_STATS_H
#define MOLA_MOTION_STATS_H

typedef struct {
    int frames;
    double seconds;
    double travel_m;       /* horizontal pelvis displacement, first to last frame */
    double path_m;         /* horizontal pelvis path length */
    double speed_mps;      /* path_m / seconds */
    double forward_m;      /* displacement along the first frame's facing direction (< 0: backwards) */
    double sideways_m;     /* displacement to the first frame's left (> 0) or right (< 0) */
    double turn_deg;       /* signed yaw change, first to last frame, unwrapped (> 0: left) */
    double rise_m;         /* max pelvis height - first frame's (jumps) */
    double drop_m;         /* first frame's pelvis height - min (squats, bows) */
    double hands_above_head_s; /* time with a wrist above the head */
    double wrist_max_m;    /* highest wrist height above the first frame's head */
    double foot_max_m;     /* highest foot height above the floor (the lowest foot of the clip) */
    double head_drop_m;    /* first frame's head height - min head height (bows, squats) */
    /* per side ([0] left, [1] right), for the captions that name one (kicks, waves, punches) */
    double foot_side_max_m[2];  /* each foot's highest height above the floor */
    double wrist_side_max_m[2]; /* each wrist's highest height above the first frame's head */
    double reach_side_m[2];     /* each wrist's farthest reach in front of the pelvis, along each frame's facing */
    double end_drop_m;          /* first frame's pelvis height - last frame's (sits down and stays: > 0) */
} motion_stats;

/* Fill *s from joints (T, J, 3), J = 22, T >= 1, fps > 0.  Returns 0, or -1
 * (mola_error) for another joint count. */
int motion_describe(motion_stats *s, const float *joints, int T, int J, double fps);

/* A short label from the numbers ("walks forward 2.1 m, turns left 85°"):
 * out receives at most n bytes, always terminated. */
void motion_stats_summary(char *out, int n, const motion_stats *s);

#endif
