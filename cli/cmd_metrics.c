/* cmd_metrics.c — `mola metrics` (not implemented yet: issue 5). */
#include "../ref/util.h"
#include "cli.h"

int cmd_metrics(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
