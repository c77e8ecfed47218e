/*
 * The two-panel pose-graph picture of vfslam-solve --svg (tools/svg.h).  One <path> per class of
 * line, so that a city of thousands of keyframes stays a file of a few hundred kilobytes; nodes are
 * zero-length subpaths with round caps (dots), which every SVG renderer draws.
 */
#include "svg.h"

#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#define SVG_PANEL 600.0  /* panel side, px */
#define SVG_GAP 40.0     /* between the panels */
#define SVG_MARGIN 20.0
#define SVG_TOP 64.0     /* title and panel labels */
#define SVG_BOTTOM 56.0  /* legend */
#define SVG_PAD 18.0     /* inside a panel, around the drawing */

#define COLOR_ODOMETRY "#9a9a9a"
#define COLOR_LOOP "#1f5fd1"
#define COLOR_REJECTED "#d62728"
#define COLOR_GPS "#1a9641"
#define COLOR_NODE "#222222"

int vfslam_svg_capture(const vfslam_t *slam, vfslam_svg_poses *out)
{
    uint32_t k, n;
    if (slam == NULL || out == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    memset(out, 0, sizeof *out);
    n = vfslam_node_count(slam);
    if (n == 0)
        return 0;
    out->pose = malloc(sizeof *out->pose * n);
    out->has = calloc(n, 1);
    if (out->pose == NULL || out->has == NULL) {
        vfslam_svg_poses_free(out);
        return VFSLAM_ERR_OUT_OF_MEMORY;
    }
    out->count = n;
    for (k = 0; k < n; ++k) {
        int64_t id;
        out->has[k] = vfslam_node_id(slam, k, &id) == VFSLAM_OK &&
                      vfslam_get_pose(slam, id, &out->pose[k], NULL) == VFSLAM_OK;
    }
    return 0;
}

void vfslam_svg_poses_free(vfslam_svg_poses *poses)
{
    if (poses == NULL)
        return;
    free(poses->pose);
    free(poses->has);
    memset(poses, 0, sizeof *poses);
}

/* --- drawing -------------------------------------------------------------------------------- */

typedef enum edge_class { EDGE_ODOMETRY, EDGE_LOOP, EDGE_REJECTED } edge_class;

/* One panel: where it sits and how map metres become pixels. */
typedef struct panel {
    double x0, y0;            /* top-left corner, px */
    double min_x, min_y;      /* map frame, m */
    double scale;             /* px per m */
    double off_x, off_y;      /* centring, px */
    const vfslam_svg_poses *poses;
} panel;

typedef struct gps_points {
    uint32_t count;
    double *xy;               /* map frame, 2 per fix */
} gps_points;

static double px(const panel *p, double x)
{
    return p->x0 + SVG_PAD + p->off_x + (x - p->min_x) * p->scale;
}

static double py(const panel *p, double y)
{
    return p->y0 + SVG_PANEL - SVG_PAD - p->off_y - (y - p->min_y) * p->scale;
}

/* Fit the panel to its poses and the GPS points. */
static void panel_fit(panel *p, const gps_points *gps)
{
    double lo_x = HUGE_VAL, lo_y = HUGE_VAL, hi_x = -HUGE_VAL, hi_y = -HUGE_VAL, w, h, room;
    uint32_t k;
    for (k = 0; k < p->poses->count; ++k) {
        const vfslam_pose *q = &p->poses->pose[k];
        if (!p->poses->has[k] || !isfinite(q->x) || !isfinite(q->y))
            continue;
        lo_x = fmin(lo_x, q->x); hi_x = fmax(hi_x, q->x);
        lo_y = fmin(lo_y, q->y); hi_y = fmax(hi_y, q->y);
    }
    for (k = 0; k < gps->count; ++k) {
        lo_x = fmin(lo_x, gps->xy[2 * k]); hi_x = fmax(hi_x, gps->xy[2 * k]);
        lo_y = fmin(lo_y, gps->xy[2 * k + 1]); hi_y = fmax(hi_y, gps->xy[2 * k + 1]);
    }
    if (!(lo_x <= hi_x)) { /* nothing to draw */
        lo_x = lo_y = -1.0;
        hi_x = hi_y = 1.0;
    }
    w = fmax(hi_x - lo_x, 1e-3);
    h = fmax(hi_y - lo_y, 1e-3);
    room = SVG_PANEL - 2.0 * SVG_PAD;
    p->scale = fmin(room / w, room / h);
    p->min_x = lo_x;
    p->min_y = lo_y;
    p->off_x = 0.5 * (room - w * p->scale);
    p->off_y = 0.5 * (room - h * p->scale);
}

static edge_class classify(const vfslam_edge *e, const vfslam_edge_status *st)
{
    if (st->verdict == VFSLAM_VERDICT_REJECTED_CYCLE || st->verdict == VFSLAM_VERDICT_REJECTED_CHI2)
        return EDGE_REJECTED;
    return e->sensor == VFSLAM_SENSOR_LOOP_CLOSURE ? EDGE_LOOP : EDGE_ODOMETRY;
}

/* Escape &, <, > and " for text and attribute values. */
static void put_text(FILE *fp, const char *s)
{
    for (; s != NULL && *s != '\0'; ++s) {
        switch (*s) {
        case '&': fputs("&amp;", fp); break;
        case '<': fputs("&lt;", fp); break;
        case '>': fputs("&gt;", fp); break;
        case '"': fputs("&quot;", fp); break;
        default: fputc(*s, fp);
        }
    }
}

/* All edges of one class in the panel as one path; returns how many were drawn. */
static uint32_t draw_edges(FILE *fp, const vfslam_t *slam, const panel *p, edge_class cls,
                           const char *style)
{
    uint32_t k, m = vfslam_edge_count(slam), drawn = 0;
    for (k = 0; k < m; ++k) {
        vfslam_edge e;
        vfslam_edge_status st;
        uint32_t a, b;
        if (vfslam_get_edge(slam, k, &e) != VFSLAM_OK)
            continue;
        if (vfslam_get_edge_status(slam, k, &st) != VFSLAM_OK)
            st.verdict = VFSLAM_VERDICT_UNCHECKED;
        if (classify(&e, &st) != cls)
            continue;
        if (vfslam_node_index(slam, e.from_id, &a) != VFSLAM_OK ||
            vfslam_node_index(slam, e.to_id, &b) != VFSLAM_OK || a >= p->poses->count ||
            b >= p->poses->count || !p->poses->has[a] || !p->poses->has[b])
            continue;
        if (drawn == 0)
            fprintf(fp, "<path %s d=\"", style);
        fprintf(fp, "M%.1f %.1fL%.1f %.1f", px(p, p->poses->pose[a].x), py(p, p->poses->pose[a].y),
                px(p, p->poses->pose[b].x), py(p, p->poses->pose[b].y));
        ++drawn;
        if (drawn % 8 == 0)
            fputc('\n', fp);
    }
    if (drawn > 0)
        fputs("\"/>\n", fp);
    return drawn;
}

static void draw_panel(FILE *fp, const vfslam_t *slam, const panel *p, const gps_points *gps,
                       const char *label, uint32_t counts[3])
{
    uint32_t k, dots = 0;
    fprintf(fp, "<rect x=\"%.1f\" y=\"%.1f\" width=\"%.1f\" height=\"%.1f\" fill=\"#ffffff\" "
                "stroke=\"#cccccc\"/>\n", p->x0, p->y0, SVG_PANEL, SVG_PANEL);
    fprintf(fp, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"15\">", p->x0, p->y0 - 8.0);
    put_text(fp, label);
    fputs("</text>\n", fp);
    counts[EDGE_ODOMETRY] = draw_edges(fp, slam, p, EDGE_ODOMETRY,
        "fill=\"none\" stroke=\"" COLOR_ODOMETRY "\" stroke-width=\"0.9\"");
    counts[EDGE_LOOP] = draw_edges(fp, slam, p, EDGE_LOOP,
        "fill=\"none\" stroke=\"" COLOR_LOOP "\" stroke-width=\"0.9\"");
    for (k = 0; k < p->poses->count; ++k) {
        if (!p->poses->has[k])
            continue;
        if (dots == 0)
            fputs("<path fill=\"none\" stroke=\"" COLOR_NODE "\" stroke-width=\"1.6\" "
                  "stroke-linecap=\"round\" d=\"", fp);
        fprintf(fp, "M%.1f %.1fh0", px(p, p->poses->pose[k].x), py(p, p->poses->pose[k].y));
        if (++dots % 12 == 0)
            fputc('\n', fp);
    }
    if (dots > 0)
        fputs("\"/>\n", fp);
    if (p->poses->count > 0 && p->poses->has[0]) /* the gauge node */
        fprintf(fp, "<circle cx=\"%.1f\" cy=\"%.1f\" r=\"4\" fill=\"none\" stroke=\"" COLOR_NODE
                    "\" stroke-width=\"1.2\"/>\n", px(p, p->poses->pose[0].x),
                py(p, p->poses->pose[0].y));
    counts[EDGE_REJECTED] = draw_edges(fp, slam, p, EDGE_REJECTED,
        "fill=\"none\" stroke=\"" COLOR_REJECTED "\" stroke-width=\"1.3\" stroke-dasharray=\"5 3\"");
    for (k = 0; k < gps->count; ++k) {
        double x = px(p, gps->xy[2 * k]), y = py(p, gps->xy[2 * k + 1]);
        if (k == 0)
            fputs("<path fill=\"none\" stroke=\"" COLOR_GPS "\" stroke-width=\"1.3\" d=\"", fp);
        fprintf(fp, "M%.1f %.1fl7 7m0 -7l-7 7", x - 3.5, y - 3.5);
        if ((k + 1) % 8 == 0)
            fputc('\n', fp);
    }
    if (gps->count > 0)
        fputs("\"/>\n", fp);
}

/* GPS fixes in the map frame: z_map = e^{-i rotation} (z_enu - (east, north)) / scale. */
static int gps_in_map_frame(const vfslam_t *slam, gps_points *out)
{
    vfslam_georef g;
    uint32_t k, n = vfslam_gps_count(slam), used = 0;
    out->count = 0;
    out->xy = NULL;
    if (n == 0 || vfslam_get_georef(slam, &g) != VFSLAM_OK || !(g.scale > 0.0))
        return 0;
    out->xy = malloc(sizeof *out->xy * 2 * n);
    if (out->xy == NULL)
        return VFSLAM_ERR_OUT_OF_MEMORY;
    for (k = 0; k < n; ++k) {
        vfslam_gps_fix f;
        double dx, dy, c = cos(g.rotation), s = sin(g.rotation);
        if (vfslam_get_gps(slam, k, &f) != VFSLAM_OK || !isfinite(f.east_m) || !isfinite(f.north_m))
            continue;
        dx = f.east_m - g.east;
        dy = f.north_m - g.north;
        out->xy[2 * used] = (c * dx + s * dy) / g.scale;
        out->xy[2 * used + 1] = (-s * dx + c * dy) / g.scale;
        ++used;
    }
    out->count = used;
    return 0;
}

static void legend_item(FILE *fp, double *x, double y, const char *sample, const char *text,
                        uint32_t count)
{
    fprintf(fp, "<path fill=\"none\" %s d=\"M%.1f %.1fh26\"/>", sample, *x, y - 4.0);
    fprintf(fp, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"13\">%s (%lu)</text>\n", *x + 32.0, y,
            text, (unsigned long)count);
    *x += 220.0;
}

int vfslam_svg_write(const char *path, const vfslam_t *slam, const vfslam_svg_poses *before,
                     const char *title, const char *after_label)
{
    vfslam_svg_poses after;
    gps_points gps;
    panel panels[2];
    uint32_t counts[2][3], total_gps;
    int npanels = before != NULL ? 2 : 1, i, rc, ok;
    double width, height, lx, ly;
    FILE *fp;
    if (path == NULL || slam == NULL)
        return VFSLAM_ERR_INVALID_ARGUMENT;
    if ((rc = vfslam_svg_capture(slam, &after)) != 0)
        return rc;
    if ((rc = gps_in_map_frame(slam, &gps)) != 0) {
        vfslam_svg_poses_free(&after);
        return rc;
    }
    total_gps = vfslam_gps_count(slam);
    memset(counts, 0, sizeof counts);
    for (i = 0; i < npanels; ++i) {
        panels[i].x0 = SVG_MARGIN + (double)i * (SVG_PANEL + SVG_GAP);
        panels[i].y0 = SVG_TOP;
        panels[i].poses = i + 1 < npanels ? before : &after;
        panel_fit(&panels[i], &gps);
    }
    width = 2.0 * SVG_MARGIN + (double)npanels * SVG_PANEL + (double)(npanels - 1) * SVG_GAP;
    height = SVG_TOP + SVG_PANEL + SVG_BOTTOM;

    if ((fp = fopen(path, "w")) == NULL) {
        vfslam_svg_poses_free(&after);
        free(gps.xy);
        return VFSLAM_ERR_IO;
    }
    fprintf(fp, "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
                "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"%.0f\" height=\"%.0f\" "
                "viewBox=\"0 0 %.0f %.0f\" font-family=\"sans-serif\">\n"
                "<rect width=\"100%%\" height=\"100%%\" fill=\"#f7f7f7\"/>\n",
            width, height, width, height);
    fprintf(fp, "<text x=\"%.1f\" y=\"26\" font-size=\"18\" font-weight=\"bold\">", SVG_MARGIN);
    put_text(fp, title != NULL ? title : "vfslam pose graph");
    fputs("</text>\n", fp);
    for (i = 0; i < npanels; ++i) {
        const char *label = i + 1 < npanels ? "before the solve: poses propagated by odometry"
                                            : (after_label != NULL ? after_label : "after the solve");
        draw_panel(fp, slam, &panels[i], &gps, label, counts[i]);
    }
    lx = SVG_MARGIN;
    ly = SVG_TOP + SVG_PANEL + 32.0;
    legend_item(fp, &lx, ly, "stroke=\"" COLOR_ODOMETRY "\" stroke-width=\"2\"", "odometry",
                counts[npanels - 1][EDGE_ODOMETRY]);
    legend_item(fp, &lx, ly, "stroke=\"" COLOR_LOOP "\" stroke-width=\"2\"", "loop closures",
                counts[npanels - 1][EDGE_LOOP]);
    legend_item(fp, &lx, ly,
                "stroke=\"" COLOR_REJECTED "\" stroke-width=\"2\" stroke-dasharray=\"5 3\"",
                "rejected edges", counts[npanels - 1][EDGE_REJECTED]);
    if (gps.count > 0 || total_gps == 0)
        legend_item(fp, &lx, ly, "stroke=\"" COLOR_GPS "\" stroke-width=\"2\"", "GPS fixes",
                    gps.count);
    else
        fprintf(fp, "<text x=\"%.1f\" y=\"%.1f\" font-size=\"13\">%lu GPS fixes not drawn: the "
                    "solve has no georeference</text>\n", lx, ly, (unsigned long)total_gps);
    fputs("</svg>\n", fp);

    ok = !ferror(fp);
    if (fclose(fp) != 0)
        ok = 0;
    if (!ok)
        (void)remove(path);
    vfslam_svg_poses_free(&after);
    free(gps.xy);
    return ok ? 0 : VFSLAM_ERR_IO;
}
