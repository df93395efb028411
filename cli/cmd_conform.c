/* cmd_conform.c — `mola conform [--engine float|fixed] [--filter ID] [--verbose] VECTORS_DIR`
 *
 * Runs the golden vectors of VECTORS_DIR/MANIFEST.tsv (doc/vectors.md)
 * through the float reference or the integer engine (conform/conform.c): checks
 * the SHA-256 of every file, prints one line per vector with its worst error
 * against its tolerance, then "N passed, N failed".  Exit status 0 when every
 * selected vector passed, else 2 (a vector failed: "N of M vectors failed";
 * or a usage / manifest error).
 */
#include <string.h>

#include "../conform/conform.h"
#include "io/util.h"
#include "cli.h"

int cmd_conform(int argc, char **argv)
{
    const char *engine = NULL, *filter = NULL, *dir = NULL;
    int verbose = 0;
    const cli_opt opts[] = {
        {"--engine", OPT_STR, &engine, 0, 0, 0, NULL},
        {"--filter", OPT_STR, &filter, 0, 0, 0, NULL},
        {"--verbose", OPT_FLAG, &verbose, 0, 0, 0, NULL},
        {"VECTORS_DIR", OPT_POS, &dir, 0, 0, 1, NULL},
    };
    if (cli_parse(argc, argv, opts, (int)(sizeof opts / sizeof *opts))) return 2;
    if (engine && strcmp(engine, "float") && strcmp(engine, "fixed")) {
        mola_error("--engine: %s is neither float nor fixed", engine);
        return 2;
    }
    conform_options o = {engine, filter, verbose, stdout};
    int passed, failed;
    if (conform_run(dir, &o, &passed, &failed)) return 2;
    if (failed) {
        mola_error("%d of %d vectors failed", failed, passed + failed);
        return 2;
    }
    return 0;
}
