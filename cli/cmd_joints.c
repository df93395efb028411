/* cmd_joints.c — `mola joints` (not implemented yet: issue 2). */
#include "../ref/util.h"
#include "cli.h"

int cmd_joints(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
