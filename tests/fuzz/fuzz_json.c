/* fuzz_json.c — libFuzzer target for json_parse (ref/io/json.c).
 * Properties beyond "no crash, no leak, no UB, no deep recursion":
 *  - a rejection records a message naming the input;
 *  - an accepted document re-emitted with sb_printf / sb_json_string
 *    parses again to the same tree (strings, numbers, key order).
 * fuzz-sources: ref/io/util.c ref/io/json.c */
#include <stdint.h>
#include <stdlib.h>
#include <string.h>

#include "io/io.h"
#include "io/util.h"

static void emit(strbuf *b, const json *j)
{
    switch (j->type) {
    case JSON_NULL: sb_printf(b, "null"); break;
    case JSON_BOOL: sb_printf(b, j->number ? "true" : "false"); break;
    case JSON_NUMBER: sb_printf(b, "%.17g", j->number); break;
    case JSON_STRING: sb_json_string(b, j->string); break;
    case JSON_ARRAY:
    case JSON_OBJECT:
        sb_printf(b, j->type == JSON_ARRAY ? "[" : "{");
        for (int i = 0; i < j->n; i++) {
            if (i) sb_printf(b, ",");
            if (j->type == JSON_OBJECT) {
                sb_json_string(b, j->keys[i]);
                sb_printf(b, ":");
            }
            emit(b, &j->items[i]);
        }
        sb_printf(b, j->type == JSON_ARRAY ? "]" : "}");
        break;
    }
}

static int same(const json *a, const json *b)
{
    if (a->type != b->type || a->n != b->n) return 0;
    if ((a->type == JSON_NUMBER || a->type == JSON_BOOL) && a->number != b->number) return 0;
    if (a->type == JSON_STRING && strcmp(a->string, b->string)) return 0;
    for (int i = 0; i < a->n; i++) {
        if (a->type == JSON_OBJECT && strcmp(a->keys[i], b->keys[i])) return 0;
        if (!same(&a->items[i], &b->items[i])) return 0;
    }
    return 1;
}

int LLVMFuzzerTestOneInput(const uint8_t *data, size_t size)
{
    json j, k;
    mola_clear_error();
    if (json_parse((const char *)data, size, "fuzz.json", &j) != 0) {
        if (!strstr(mola_last_error(), "fuzz.json")) abort();
        return 0;
    }
    strbuf b = {0};
    emit(&b, &j);
    if (b.failed) abort();
    if (json_parse(b.buf, b.len, "again.json", &k) != 0) abort();
    if (!same(&j, &k)) abort();
    json_free(&k);
    sb_free(&b);
    json_free(&j);
    return 0;
}
