/* The examples' file reader: the whole file at `path` in one buffer. */
#ifndef SAPSOM_EXAMPLES_READ_FILE_H
#define SAPSOM_EXAMPLES_READ_FILE_H

#include <stdio.h>
#include <stdlib.h>

/* The whole file at `path` (its length in *len), or NULL (the reason on
 * stderr); the caller frees it. */
static unsigned char *read_file(const char *path, size_t *len) {
    FILE *f = fopen(path, "rb");
    if (f == NULL) {
        perror(path);
        return NULL;
    }
    unsigned char *data = NULL;
    size_t cap = 0;
    *len = 0;
    for (;;) {
        if (*len == cap) {
            cap = cap ? 2 * cap : 65536;
            unsigned char *grown = realloc(data, cap);
            if (grown == NULL) {
                free(data);
                fclose(f);
                return NULL;
            }
            data = grown;
        }
        size_t got = fread(data + *len, 1, cap - *len, f);
        *len += got;
        if (got == 0) {
            break;
        }
    }
    fclose(f);
    return data;
}

#endif
