/*
 * Ingestion: keyframes, edges and GPS fixes, validated at the door and stored in the arena.
 * Every call is O(1) and allocation-free; a rejected call changes nothing.
 */
#include <math.h>
#include <string.h>

#include "core/internal.h"
#include "core/se2.h"
#include "core/splitmix.h"
#include "equations/equations.h"
#include "geo/geo.h"
#include "ingest/ingest.h"

#define CHECK_HANDLE(slam)                                           \
    do {                                                             \
        if (!(slam) || (slam)->magic != VFS_MAGIC)                   \
            return VFSLAM_ERR_INVALID_ARGUMENT;                      \
    } while (0)

/* ids are often consecutive, so spread them over the table (splitmix64's first output from
 * state id) */
static uint32_t id_hash(int64_t id)
{
    return (uint32_t)vfs_splitmix64_mix((uint64_t)id + VFS_SPLITMIX64_GAMMA);
}

/* The slot holding `id`, or the empty slot where it would go. */
static uint32_t id_slot(const struct vfslam *slam, int64_t id)
{
    uint32_t mask = slam->id_capacity - 1, s = id_hash(id) & mask;
    while (slam->id_slots[s] != VFS_NO_INDEX && slam->node_ids[slam->id_slots[s]] != id)
        s = (s + 1) & mask;
    return s;
}

uint32_t vfs_find_node(const struct vfslam *slam, int64_t id)
{
    return slam->id_slots[id_slot(slam, id)];
}

int vfslam_add_keyframe(vfslam_t *slam, int64_t id, double timestamp)
{
    uint32_t slot, index;
    CHECK_HANDLE(slam);
    if (!isfinite(timestamp))
        return vfs_fail(slam, VFSLAM_ERR_NOT_FINITE, "keyframe %lld: timestamp is not finite",
                        (long long)id);
    slot = id_slot(slam, id);
    if (slam->id_slots[slot] != VFS_NO_INDEX)
        return vfs_fail(slam, VFSLAM_ERR_DUPLICATE_NODE, "keyframe %lld already added", (long long)id);
    if (slam->node_count >= slam->limits.max_nodes)
        return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "keyframe %lld: max_nodes = %u reached",
                        (long long)id, slam->limits.max_nodes);
    index = slam->node_count++;
    slam->id_slots[slot] = index;
    slam->node_ids[index] = id;
    slam->node_time[index] = timestamp;
    slam->pose[index].x = slam->pose[index].y = slam->pose[index].theta = 0.0;
    /* §4: the first keyframe is the gauge, at the origin of the map frame */
    slam->pose_source[index] = index == 0 ? VFSLAM_POSE_PROPAGATED : VFSLAM_POSE_NONE;
    slam->pose_edge[index] = VFS_NO_INDEX;
    vfs_clear_error(slam);
    return VFSLAM_OK;
}

/* Give a node without a pose one composed along the new edge, so every keyframe has a pose as
 * soon as it is connected (streaming read-back before the next solve). */
static void propagate_pose(struct vfslam *slam, uint32_t k)
{
    const vfs_edge_rec *E = &slam->edges[k];
    vfslam_pose z;
    int extends = 1;
    z.x = E->dx; z.y = E->dy; z.theta = E->dtheta;
    if (slam->pose_source[E->to] == VFSLAM_POSE_NONE && slam->pose_source[E->from] != VFSLAM_POSE_NONE) {
        slam->pose[E->to] = vfs_se2_compose(slam->pose[E->from], z);
        slam->pose_source[E->to] = VFSLAM_POSE_PROPAGATED;
        slam->pose_edge[E->to] = k;
    } else if (slam->pose_source[E->from] == VFSLAM_POSE_NONE &&
               slam->pose_source[E->to] != VFSLAM_POSE_NONE) {
        slam->pose[E->from] = vfs_se2_compose(slam->pose[E->to], vfs_se2_inverse(z));
        slam->pose_source[E->from] = VFSLAM_POSE_PROPAGATED;
        slam->pose_edge[E->from] = k;
    } else {
        extends = 0;
    }
    /* an edge that placed no new keyframe closes a cycle (or joins posed parts): a solve has
     * something to do (vfslam_update) */
    if (!extends) slam->cycle_edges_since_solve++;
}

int vfslam_add_edge(vfslam_t *slam, const vfslam_edge *edge)
{
    vfs_edge_rec rec;
    uint32_t from, to, k;
    double bad_pivot = 0.0;
    int rc, i;
    CHECK_HANDLE(slam);
    if (!edge) return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "edge is NULL");
    if ((int)edge->sensor < 0 || (int)edge->sensor >= VFSLAM_SENSOR_COUNT)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT, "edge %lld->%lld: sensor %d unknown",
                        (long long)edge->from_id, (long long)edge->to_id, (int)edge->sensor);
    if (!isfinite(edge->dx) || !isfinite(edge->dy) || !isfinite(edge->dtheta))
        return vfs_fail(slam, VFSLAM_ERR_NOT_FINITE, "edge %lld->%lld: measurement is not finite",
                        (long long)edge->from_id, (long long)edge->to_id);
    /* beyond this the squares in chi2 and the propagated poses overflow */
    if (fabs(edge->dx) > VFS_MAX_TRANSLATION || fabs(edge->dy) > VFS_MAX_TRANSLATION ||
        fabs(edge->dtheta) > VFS_MAX_TRANSLATION)
        return vfs_fail(slam, VFSLAM_ERR_NOT_FINITE,
                        "edge %lld->%lld: |dx|, |dy| and |dtheta| must be at most %g",
                        (long long)edge->from_id, (long long)edge->to_id, VFS_MAX_TRANSLATION);
    for (i = 0; i < 6; ++i)
        if (!isfinite(edge->information[i]))
            return vfs_fail(slam, VFSLAM_ERR_NOT_FINITE,
                            "edge %lld->%lld: information[%d] is not finite",
                            (long long)edge->from_id, (long long)edge->to_id, i);
    if (edge->from_id == edge->to_id)
        return vfs_fail(slam, VFSLAM_ERR_SELF_LOOP, "edge %lld->%lld", (long long)edge->from_id,
                        (long long)edge->to_id);
    from = vfs_find_node(slam, edge->from_id);
    to = vfs_find_node(slam, edge->to_id);
    if (from == VFS_NO_INDEX || to == VFS_NO_INDEX)
        return vfs_fail(slam, VFSLAM_ERR_UNKNOWN_NODE, "edge %lld->%lld: keyframe %lld not added",
                        (long long)edge->from_id, (long long)edge->to_id,
                        (long long)(from == VFS_NO_INDEX ? edge->from_id : edge->to_id));
    if (slam->edge_count >= slam->limits.max_edges)
        return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "edge %lld->%lld: max_edges = %u reached",
                        (long long)edge->from_id, (long long)edge->to_id, slam->limits.max_edges);

    memset(&rec, 0, sizeof rec);
    rec.from = from;
    rec.to = to;
    rec.dx = edge->dx;
    rec.dy = edge->dy;
    rec.dtheta = edge->dtheta;
    rec.cos_dtheta = cos(edge->dtheta);
    rec.sin_dtheta = sin(edge->dtheta);
    memcpy(rec.info, edge->information, sizeof rec.info);
    rec.sensor = (uint8_t)edge->sensor;
    rc = vfs_edge_weights(&rec, &bad_pivot);
    if (rc != VFSLAM_OK)
        return vfs_fail(slam, rc, "edge %lld->%lld: Cholesky pivot %g", (long long)edge->from_id,
                        (long long)edge->to_id, bad_pivot);
    k = slam->edge_count;
    /* §2: the two complex equations, checked; their kinds and residual covariances are kept, the
     * coefficients are not (the seed derives them again, vfs_edge_triplets) */
    rc = vfs_edge_equations(&rec, k, slam->config.eps_thres, NULL);
    if (rc != VFSLAM_OK)
        /* finite, positive definite, but so small an information that its covariance overflows */
        return vfs_fail(slam, VFSLAM_ERR_NOT_POSITIVE_DEFINITE,
                        "edge %lld->%lld: information too small, its covariance overflows",
                        (long long)edge->from_id, (long long)edge->to_id);
    slam->edges[k] = rec;
    memset(&slam->checks[k], 0, sizeof slam->checks[k]);
    slam->edge_count = k + 1;
    /* a streaming policy solves on loop closures: declared ones, or any edge that is not the
     * step from the previous keyframe */
    if (rec.sensor == VFSLAM_SENSOR_LOOP_CLOSURE || !(to == from + 1 || from == to + 1))
        slam->closures_since_solve++;
    propagate_pose(slam, k);
    vfs_clear_error(slam);
    return VFSLAM_OK;
}

static int check_gps(struct vfslam *slam, int64_t node_id, double a, double b, double std_m,
                     int local, uint32_t *node)
{
    if (!isfinite(a) || !isfinite(b) || !isfinite(std_m) ||
        (local && (fabs(a) > VFS_MAX_TRANSLATION || fabs(b) > VFS_MAX_TRANSLATION)) ||
        std_m > VFS_MAX_TRANSLATION)
        return vfs_fail(slam, VFSLAM_ERR_NOT_FINITE, "GPS fix on %lld: not finite or beyond %g",
                        (long long)node_id, VFS_MAX_TRANSLATION);
    if (!(std_m > 0.0))
        return vfs_fail(slam, VFSLAM_ERR_BAD_GPS, "GPS fix on %lld: std_m = %g must be > 0",
                        (long long)node_id, std_m);
    *node = vfs_find_node(slam, node_id);
    if (*node == VFS_NO_INDEX)
        return vfs_fail(slam, VFSLAM_ERR_UNKNOWN_NODE, "GPS fix on %lld: keyframe not added",
                        (long long)node_id);
    if (slam->gps_count >= slam->limits.max_gps_fixes)
        return vfs_fail(slam, VFSLAM_ERR_CAPACITY, "GPS fix on %lld: max_gps_fixes = %u reached",
                        (long long)node_id, slam->limits.max_gps_fixes);
    return VFSLAM_OK;
}

static void store_gps(struct vfslam *slam, const vfs_gps_rec *rec)
{
    slam->gps[slam->gps_count++] = *rec;
    vfs_clear_error(slam);
}

int vfslam_add_gps(vfslam_t *slam, int64_t node_id, double latitude_deg, double longitude_deg,
                   double std_m)
{
    vfs_gps_rec rec;
    uint32_t node = VFS_NO_INDEX;
    int rc;
    CHECK_HANDLE(slam);
    rc = check_gps(slam, node_id, latitude_deg, longitude_deg, std_m, 0, &node);
    if (rc != VFSLAM_OK) return rc;
    if (!(latitude_deg >= -90.0 && latitude_deg <= 90.0) ||
        !(longitude_deg >= -180.0 && longitude_deg <= 180.0))
        return vfs_fail(slam, VFSLAM_ERR_BAD_GPS,
                        "GPS fix on %lld: latitude %g / longitude %g out of range",
                        (long long)node_id, latitude_deg, longitude_deg);
    if (slam->gps_mode == 2)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "GPS fix on %lld: this handle already holds local east/north fixes",
                        (long long)node_id);
    if (!vfs_geo_available())
        return vfs_fail(slam, VFSLAM_ERR_NOT_AVAILABLE,
                        "GPS fix on %lld: built without GeographicLib; use vfslam_add_gps_local",
                        (long long)node_id);
    memset(&rec, 0, sizeof rec);
    rec.node = node;
    rec.latitude_deg = latitude_deg;
    rec.longitude_deg = longitude_deg;
    rec.std_m = std_m;
    if (slam->gps_mode == 0) {
        /* §5: the first fix is the local frame's origin; later ones are east/north of it */
        rec.east_m = rec.north_m = 0.0;
    } else {
        rc = vfs_geo_forward(slam->gps_origin_lat, slam->gps_origin_lon, latitude_deg,
                             longitude_deg, &rec.east_m, &rec.north_m);
        if (rc != VFSLAM_OK)
            return vfs_fail(slam, rc, "GPS fix on %lld: geodetic conversion failed", (long long)node_id);
    }
    if (slam->gps_mode == 0) {
        slam->gps_mode = 1;
        slam->gps_origin_lat = latitude_deg;
        slam->gps_origin_lon = longitude_deg;
    }
    store_gps(slam, &rec);
    return VFSLAM_OK;
}

int vfslam_add_gps_local(vfslam_t *slam, int64_t node_id, double east_m, double north_m,
                         double std_m)
{
    vfs_gps_rec rec;
    uint32_t node = VFS_NO_INDEX;
    int rc;
    CHECK_HANDLE(slam);
    rc = check_gps(slam, node_id, east_m, north_m, std_m, 1, &node);
    if (rc != VFSLAM_OK) return rc;
    if (slam->gps_mode == 1)
        return vfs_fail(slam, VFSLAM_ERR_INVALID_ARGUMENT,
                        "GPS fix on %lld: this handle already holds geodetic fixes", (long long)node_id);
    memset(&rec, 0, sizeof rec);
    rec.node = node;
    rec.is_local = 1;
    rec.latitude_deg = rec.longitude_deg = NAN;
    rec.east_m = east_m;
    rec.north_m = north_m;
    rec.std_m = std_m;
    slam->gps_mode = 2;
    store_gps(slam, &rec);
    return VFSLAM_OK;
}

void vfs_checkpoint_take(const struct vfslam *slam, vfs_checkpoint *cp)
{
    cp->node_count = slam->node_count;
    cp->edge_count = slam->edge_count;
    cp->gps_count = slam->gps_count;
    cp->gps_mode = slam->gps_mode;
    cp->closures_since_solve = slam->closures_since_solve;
    cp->cycle_edges_since_solve = slam->cycle_edges_since_solve;
    cp->gps_origin_lat = slam->gps_origin_lat;
    cp->gps_origin_lon = slam->gps_origin_lon;
}

void vfs_checkpoint_restore(struct vfslam *slam, const vfs_checkpoint *cp)
{
    uint32_t k;
    /* Remove ids newest first: each removed entry is then the last one any probe went past,
     * so clearing its slot cannot break the probe chain of an older id. */
    while (slam->node_count > cp->node_count) {
        uint32_t index = --slam->node_count;
        slam->id_slots[id_slot(slam, slam->node_ids[index])] = VFS_NO_INDEX;
    }
    slam->edge_count = cp->edge_count;
    slam->gps_count = cp->gps_count;
    slam->gps_mode = cp->gps_mode;
    slam->closures_since_solve = cp->closures_since_solve;
    slam->cycle_edges_since_solve = cp->cycle_edges_since_solve;
    slam->gps_origin_lat = cp->gps_origin_lat;
    slam->gps_origin_lon = cp->gps_origin_lon;
    /* poses that only the removed edges had propagated go back to none */
    for (k = 0; k < slam->node_count; ++k)
        if (slam->pose_source[k] == VFSLAM_POSE_PROPAGATED && slam->pose_edge[k] != VFS_NO_INDEX &&
            slam->pose_edge[k] >= cp->edge_count) {
            slam->pose_source[k] = VFSLAM_POSE_NONE;
            slam->pose_edge[k] = VFS_NO_INDEX;
        }
}

/* --- read-back ---------------------------------------------------------------------------- */

int vfslam_get_counts(const vfslam_t *slam, vfslam_counts *counts)
{
    CHECK_HANDLE(slam);
    if (!counts) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "counts is NULL");
    counts->nodes = slam->node_count;
    counts->edges = slam->edge_count;
    counts->gps_fixes = slam->gps_count;
    counts->max_nodes = slam->limits.max_nodes;
    counts->max_edges = slam->limits.max_edges;
    counts->max_gps_fixes = slam->limits.max_gps_fixes;
    return VFSLAM_OK;
}

uint32_t vfslam_node_count(const vfslam_t *slam)
{
    return (slam && slam->magic == VFS_MAGIC) ? slam->node_count : 0;
}

uint32_t vfslam_edge_count(const vfslam_t *slam)
{
    return (slam && slam->magic == VFS_MAGIC) ? slam->edge_count : 0;
}

uint32_t vfslam_gps_count(const vfslam_t *slam)
{
    return (slam && slam->magic == VFS_MAGIC) ? slam->gps_count : 0;
}

int vfslam_node_id(const vfslam_t *slam, uint32_t index, int64_t *id)
{
    CHECK_HANDLE(slam);
    if (!id) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "id is NULL");
    if (index >= slam->node_count)
        return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "keyframe index %u: the handle has %u",
                             index, slam->node_count);
    *id = slam->node_ids[index];
    return VFSLAM_OK;
}

/* The first step of every read-back call that names a keyframe by id: a handle, somewhere to
 * write (`out`), and the id's index in *k. */
static int find_for_read(const vfslam_t *slam, int64_t id, const void *out, uint32_t *k)
{
    CHECK_HANDLE(slam);
    if (!out) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "output pointer is NULL");
    *k = vfs_find_node(slam, id);
    if (*k == VFS_NO_INDEX)
        return vfs_fail_read(slam, VFSLAM_ERR_UNKNOWN_NODE, "keyframe %lld not added", (long long)id);
    return VFSLAM_OK;
}

int vfslam_node_index(const vfslam_t *slam, int64_t id, uint32_t *index)
{
    uint32_t k;
    int rc = find_for_read(slam, id, index, &k);
    if (rc == VFSLAM_OK) *index = k;
    return rc;
}

int vfslam_node_timestamp(const vfslam_t *slam, int64_t id, double *timestamp)
{
    uint32_t k;
    int rc = find_for_read(slam, id, timestamp, &k);
    if (rc == VFSLAM_OK) *timestamp = slam->node_time[k];
    return rc;
}

int vfslam_get_pose(const vfslam_t *slam, int64_t id, vfslam_pose *pose, vfslam_pose_source *source)
{
    uint32_t k;
    int rc = find_for_read(slam, id, pose, &k);
    if (rc != VFSLAM_OK) return rc;
    if (source) *source = (vfslam_pose_source)slam->pose_source[k];
    /* "not yet" is an answer, not a refusal: the message stays the last failure's */
    if (slam->pose_source[k] == VFSLAM_POSE_NONE) return VFSLAM_ERR_NO_SOLUTION;
    *pose = slam->pose[k];
    return VFSLAM_OK;
}

int vfslam_get_edge(const vfslam_t *slam, uint32_t index, vfslam_edge *edge)
{
    const vfs_edge_rec *E;
    CHECK_HANDLE(slam);
    if (!edge) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "edge is NULL");
    if (index >= slam->edge_count)
        return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "edge index %u: the handle has %u",
                             index, slam->edge_count);
    E = &slam->edges[index];
    edge->from_id = slam->node_ids[E->from];
    edge->to_id = slam->node_ids[E->to];
    edge->dx = E->dx;
    edge->dy = E->dy;
    edge->dtheta = E->dtheta;
    memcpy(edge->information, E->info, sizeof edge->information);
    edge->sensor = (vfslam_sensor)E->sensor;
    return VFSLAM_OK;
}

int vfslam_get_gps(const vfslam_t *slam, uint32_t index, vfslam_gps_fix *fix)
{
    const vfs_gps_rec *G;
    CHECK_HANDLE(slam);
    if (!fix) return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "fix is NULL");
    if (index >= slam->gps_count)
        return vfs_fail_read(slam, VFSLAM_ERR_INVALID_ARGUMENT, "GPS fix index %u: the handle has %u",
                             index, slam->gps_count);
    G = &slam->gps[index];
    fix->node_id = slam->node_ids[G->node];
    fix->is_local = G->is_local;
    fix->latitude_deg = G->latitude_deg;
    fix->longitude_deg = G->longitude_deg;
    fix->east_m = G->east_m;
    fix->north_m = G->north_m;
    fix->std_m = G->std_m;
    return VFSLAM_OK;
}
