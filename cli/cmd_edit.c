/* cmd_edit.c — `mola edit` (not implemented yet: issue 6). */
#include "../ref/util.h"
#include "cli.h"

int cmd_edit(int argc, char **argv)
{
    (void)argc;
    (void)argv;
    mola_error("not implemented yet");
    return 2;
}
