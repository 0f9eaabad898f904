/* VTI client C API — connect a C or C++ tire model to the VTI terrain daemon.
 *
 * Link with -lvti_client (the cdylib of crates/vti-client). Every function returns 0 (or a
 * non-negative id) on success and -1 on failure; vti_last_error() then says why (per thread).
 * The structs are the wire types of docs/PROTOCOL.md, byte for byte. SI units, world frame
 * x forward, y left, z up. A tick: send the wheel state, wait for its patch, query the road,
 * send the contact forces (the forces the tire puts on the soil), wait for the soil energy.
 */
#ifndef VTI_H
#define VTI_H

#include <stdint.h>

#ifdef __cplusplus
extern "C" {
#endif

#define VTI_PROTOCOL_VERSION 3u
#define VTI_MAX_CONTACTS 4096u
#define VTI_TOTAL_WHEEL_ID 0xFFFFFFFFu

typedef struct VtiClient VtiClient;

typedef struct VtiWheelState {
    uint32_t version; /* set by the library */
    uint32_t wheel_id;
    uint64_t tick;
    double sim_time_s;
    double position_m[3];
    double orientation_wxyz[4];
    double linear_velocity_m_s[3];
    double angular_velocity_rad_s[3];
    double radius_m;
    double width_m;
} VtiWheelState; /* 144 bytes */

typedef struct VtiContactPoint {
    double position_m[3];
    float force_n[3]; /* on the soil; pressing down: z < 0 */
    float area_m2;
    float slip_velocity_m_s[2];
} VtiContactPoint; /* 48 bytes */

typedef struct VtiSoilEnergy {
    uint32_t version;
    uint32_t wheel_id;
    uint64_t tick;
    double energy_step_j;
    double energy_total_j;
    double power_w;
    double peak_sinkage_m;
    uint64_t soil_step; /* soil steps done (the soil steps at its own rate) */
} VtiSoilEnergy; /* 56 bytes */

typedef struct VtiRoadSample {
    double height_m;
    double dzdx;
    double dzdy;
    double stiffness_pa_m;
    double damping_pa_s_m;
    double cohesion_pa;
    double friction_angle_rad;
    double shear_modulus_k_m;
    uint32_t uscs;
    uint32_t _pad;
    double surface_stress_pa; /* the surface's current equilibrium pressure */
} VtiRoadSample;

typedef struct VtiPatchHeader {
    uint32_t version;
    uint32_t wheel_id;
    uint64_t tick;
    double origin_m[2]; /* world (x, y) of node (0, 0) */
    double height_datum_m; /* node heights are relative to this */
    double spacing_m;
    uint32_t nx, ny; /* nx * ny nodes, x fastest */
    uint64_t soil_step;
    uint64_t contacts_tick; /* UINT64_MAX: none yet */
} VtiPatchHeader; /* 72 bytes */

typedef struct VtiPatchNode {
    float height_m;
    float normal[3];
    float stiffness_pa_m;
    float damping_pa_s_m;
    float cohesion_pa;
    float friction_angle_rad;
    float shear_modulus_k_m;
    uint8_t uscs;
    uint8_t _pad[3];
    float surface_stress_pa;
} VtiPatchNode; /* 44 bytes */

const char *vti_last_error(void);
VtiClient *vti_connect(const char *instance, const char *name, double timeout_s);
void vti_disconnect(VtiClient *client); /* releases every wheel it still holds */
int32_t vti_register_wheel(VtiClient *client, int32_t wanted /* <0: any */, double timeout_s);
/* The tick a registered wheel starts at (UINT64_MAX if this client holds no such wheel). */
uint64_t vti_wheel_start_tick(VtiClient *client, uint32_t wheel);
int vti_release_wheel(VtiClient *client, uint32_t wheel, double timeout_s);
int vti_send_wheel_state(VtiClient *client, const VtiWheelState *state);
int vti_send_contacts(VtiClient *client, uint32_t wheel, uint64_t tick, const VtiContactPoint *points, uint32_t n);
int vti_wait_patch(VtiClient *client, uint32_t wheel, uint64_t tick, double timeout_s);
int vti_road(VtiClient *client, uint32_t wheel, double x, double y, VtiRoadSample *out);
int vti_wait_energy(VtiClient *client, uint32_t wheel, uint64_t tick, double timeout_s, VtiSoilEnergy *out);
/* Copies the latest patch of a wheel: the header, and the nodes if `capacity` holds them all;
 * *count gets the node count either way (capacity 0 and nodes NULL: only size it). For the
 * tire functions of vti_tire.h. */
int vti_patch(VtiClient *client, uint32_t wheel, VtiPatchHeader *header, VtiPatchNode *nodes, uint32_t capacity,
              uint32_t *count);

#ifdef __cplusplus
}
#endif
#endif
