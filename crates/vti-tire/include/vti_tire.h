/* VTI traction model and tires, C API — the same pressure, shear and bulldozing code as the
 * Rust and Python tire models.
 *
 * Link with -lvti_tire (the cdylib of crates/vti-tire) and -lvti_client (vti.h). Patches come
 * from vti_patch() of the client. Functions return 0 on success and -1 on failure, with the
 * reason in vti_tire_last_error() (per thread). SI units, world frame x forward, y left, z up.
 *
 *   VtiTractionParams p; vti_traction_defaults(&p);
 *   VtiRigidTireSpec s; vti_rigid_tire_defaults(&s);
 *   VtiTire *t = vti_rigid_tire_new(&s);
 *   ... vti_wait_patch(c, wheel, tick, 5.0); vti_patch(c, wheel, &h, nodes, cap, &n);
 *   VtiPose pose = {...}; VtiTireForces f; VtiContactPoint pts[VTI_MAX_CONTACTS];
 *   vti_tire_contact(t, &p, &h, nodes, n, &pose, dt, &f, pts, VTI_MAX_CONTACTS);
 *   vti_send_contacts(c, wheel, tick, pts, f.n_contacts);   (and apply f.spindle_force_n)
 */
#ifndef VTI_TIRE_H
#define VTI_TIRE_H

#include "vti.h"

#ifdef __cplusplus
extern "C" {
#endif

typedef struct VtiTractionParams {
    double rubber_friction;        /* mu of the interlock blend */
    double interlock_velocity_m_s; /* k_s */
    double unit_weight_n_m3;       /* gamma, for bulldozing */
    double damping_scale;          /* factor on the patch's damping (1; 1/(1 + C dt / m) for an explicit wheel) */
} VtiTractionParams;

typedef struct VtiContactSample {
    double position_m[3];
    double velocity_m_s[3]; /* of the tire surface at the point */
    double area_m2;
} VtiContactSample;

typedef struct VtiPointForce {
    double force_on_soil_n[3];
    double penetration_m;
    double pressure_pa;
    double shear_pa;
    double slip_velocity_m_s[2];
    double damping_n_s_m; /* the point's normal damping before damping_scale */
} VtiPointForce;

typedef struct VtiRigidTireSpec {
    double radius_m;
    double width_m;
    uint32_t lugs;
    uint32_t _pad;
    double lug_height_m;
    double lug_width_m;
    double chevron_deg;
    double point_spacing_m;
} VtiRigidTireSpec;

typedef struct VtiFlexTireSpec {
    double radius_m;
    double width_m;
    double radial_stiffness_pa_m; /* the tread bed: pressure per metre of deflection */
    double radial_damping_pa_s_m;
    double max_deflection_m;
    double point_spacing_m;
} VtiFlexTireSpec;

typedef struct VtiPose {
    double centre_m[3];
    double spin_angle_rad; /* about the axle, rolling forward positive */
    double velocity_m_s[3];
    double spin_rate_rad_s;
    double heading_rad; /* forward direction, counter-clockwise from +x */
} VtiPose;

typedef struct VtiTireForces {
    double spindle_force_n[3]; /* of the soil on the spindle */
    double spindle_moment_nm[3]; /* about the spindle centre */
    double max_penetration_m;
    double bulldozing_n;
    double damping_n_s_m;
    uint32_t n_contacts;
    uint32_t _pad;
} VtiTireForces;

typedef struct VtiTire VtiTire;

const char *vti_tire_last_error(void);
void vti_traction_defaults(VtiTractionParams *out);
void vti_rigid_tire_defaults(VtiRigidTireSpec *out);
void vti_flex_tire_defaults(VtiFlexTireSpec *out);
/* The traction model at n points; shear_memory[i] (Janosi j, m) is advanced in place. */
int vti_point_forces(const VtiTractionParams *params, const VtiPatchHeader *header, const VtiPatchNode *nodes,
                     uint32_t n_nodes, const VtiContactSample *samples, double *shear_memory, uint32_t n, double dt_s,
                     VtiPointForce *out);
double vti_bulldozing_force(double width_m, double depth_m, double unit_weight_n_m3, double cohesion_pa,
                            double friction_angle_rad);
VtiTire *vti_rigid_tire_new(const VtiRigidTireSpec *spec); /* NULL on a bad spec */
VtiTire *vti_flex_tire_new(const VtiFlexTireSpec *spec);   /* NULL on a bad spec */
void vti_tire_free(VtiTire *tire);
double vti_tire_outer_radius(const VtiTire *tire);
int vti_tire_contact(VtiTire *tire, const VtiTractionParams *params, const VtiPatchHeader *header,
                     const VtiPatchNode *nodes, uint32_t n_nodes, const VtiPose *pose, double dt_s, VtiTireForces *out,
                     VtiContactPoint *points, uint32_t capacity);

#ifdef __cplusplus
}
#endif
#endif
