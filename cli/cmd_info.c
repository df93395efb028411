/* cmd_info.c — `mola info [MODEL]`: config, parameter counts, memory needed
 * (issue 2, item 4).  MODEL defaults to the bundled model (cli_default_model). */
#include <stdio.h>

#include "../ref/model.h"
#include "../ref/util.h"
#include "cli.h"

int cmd_info(int argc, char **argv)
{
    const char *path = NULL, *model = NULL;
    cli_opt opts[] = {
        { "MODEL", OPT_POS, &path, 0, 0, 0 },
        { "--model", OPT_STR, &model, 0, 0, 0 },
    };
    if (cli_parse(argc, argv, opts, 2)) return 2;
    if (path && model) {
        mola_error("give the model once (MODEL or --model)");
        return 2;
    }
    if (!path) path = model ? model : cli_default_model();
    mola_model m;
    if (mola_model_load(&m, path, 0)) return 2;
    mola_model_info(stdout, &m);
    mola_model_free(&m);
    return 0;
}
