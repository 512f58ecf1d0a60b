/* error.c - status table, error messages and warnings of a context.
 * GPL-2.0-or-later. */
#include "trs_internal.h"

#include <stdio.h>
#include <string.h>

#define TRS_STATUS_TEXT_(name, value, text) [value] = text,
static const char *const status_text[] = {TRS_STATUS_TABLE(TRS_STATUS_TEXT_)};
#undef TRS_STATUS_TEXT_

TRS_API const char *trs_errstr(int status)
{
    if (status < 0 || status >= TRS_STATUS_COUNT_)
        return "unknown status";
    return status_text[status];
}

TRS_API const char *trs_version(void) { return TRS_VERSION_STRING; }

int trs_err(trs_ctx *ctx, int code, const char *fmt, ...)
{
    va_list ap;
    if (!ctx)
        return code;
    va_start(ap, fmt);
    vsnprintf(ctx->errmsg, sizeof ctx->errmsg, fmt, ap);
    va_end(ap);
    return code;
}

void trs_err_append(trs_ctx *ctx, const char *fmt, ...)
{
    va_list ap;
    size_t len;
    if (!ctx)
        return;
    len = strlen(ctx->errmsg);
    if (len + 1 >= sizeof ctx->errmsg)
        return;
    va_start(ap, fmt);
    vsnprintf(ctx->errmsg + len, sizeof ctx->errmsg - len, fmt, ap);
    va_end(ap);
}

void trs_warn(trs_ctx *ctx, const char *fmt, ...)
{
    char buf[TRS_ERRMSG_MAX];
    va_list ap;
    if (!ctx || !ctx->log)
        return;
    va_start(ap, fmt);
    vsnprintf(buf, sizeof buf, fmt, ap);
    va_end(ap);
    ctx->log(buf, ctx->log_user);
}
