/* A C tire model on VTI's own traction model and rigid tire (vti_tire.h): sinks the paper's
 * rigid lugged tire into the soil and drives it, checking what comes back against the closed
 * forms. Usage: c_tire INSTANCE TICKS */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "vti_tire.h"

#define CHECK(call)                                                                              \
    do {                                                                                         \
        if ((call) < 0) {                                                                        \
            fprintf(stderr, "c_tire: %s failed: %s | %s\n", #call, vti_last_error(), vti_tire_last_error()); \
            return 1;                                                                            \
        }                                                                                        \
    } while (0)
#define EXPECT(cond, ...)                          \
    do {                                           \
        if (!(cond)) {                             \
            fprintf(stderr, "c_tire: " __VA_ARGS__); \
            fprintf(stderr, "\n");                 \
            return 1;                              \
        }                                          \
    } while (0)

static VtiPatchNode nodes[65536];
static VtiContactPoint points[VTI_MAX_CONTACTS];

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: c_tire INSTANCE TICKS\n");
        return 2;
    }
    _Static_assert(sizeof(VtiPatchHeader) == 72, "patch header layout");
    _Static_assert(sizeof(VtiPatchNode) == 44, "patch node layout");
    /* The Rust types of vti-tire, #[repr(C)] (pinned there by c_layouts_match_vti_tire_h). */
    _Static_assert(sizeof(VtiTractionParams) == 32, "traction params layout");
    _Static_assert(sizeof(VtiContactSample) == 56, "contact sample layout");
    _Static_assert(sizeof(VtiPointForce) == 72, "point force layout");
    _Static_assert(sizeof(VtiRigidTireSpec) == 56, "rigid tire spec layout");
    _Static_assert(sizeof(VtiFlexTireSpec) == 48, "flexible tire spec layout");
    _Static_assert(sizeof(VtiPose) == 72, "pose layout");
    long ticks = strtol(argv[2], NULL, 10);
    VtiTractionParams params;
    vti_traction_defaults(&params);
    VtiRigidTireSpec spec;
    vti_rigid_tire_defaults(&spec);
    EXPECT(spec.radius_m == 0.6 && spec.lugs == 16 && params.damping_scale == 1.0, "defaults");
    VtiRigidTireSpec bad = spec;
    bad.radius_m = -1.0;
    EXPECT(vti_rigid_tire_new(&bad) == NULL && strstr(vti_tire_last_error(), "radius_m"), "a bad spec is refused by name: %s",
           vti_tire_last_error());
    VtiTire *tire = vti_rigid_tire_new(&spec);
    EXPECT(tire != NULL, "rigid tire: %s", vti_tire_last_error());
    double outer = vti_tire_outer_radius(tire);

    VtiClient *c = vti_connect(argv[1], "c_tire", 20.0);
    EXPECT(c != NULL, "connect: %s", vti_last_error());
    int32_t wheel = vti_register_wheel(c, -1, 10.0);
    CHECK(wheel);
    uint64_t start = vti_wheel_start_tick(c, (uint32_t)wheel);
    double dt = 0.05, x = 0.35, y = 0.5, fz = 0.0, total = 0.0;
    for (long i = 0; i < ticks; i++) {
        uint64_t k = start + (uint64_t)i;
        /* 2 mm a tick into the soil for the first half, then forward at 0.5 m/s with 10 % slip. */
        int sinking = i < ticks / 2;
        double z = outer - 0.002 * (double)((sinking ? i : ticks / 2) + 1);
        double vx = sinking ? 0.0 : 0.5, omega = sinking ? 0.0 : 0.5 / (0.9 * spec.radius_m);
        if (!sinking) x += vx * dt;
        VtiWheelState s;
        memset(&s, 0, sizeof s);
        s.wheel_id = (uint32_t)wheel;
        s.tick = k;
        s.position_m[0] = x;
        s.position_m[1] = y;
        s.position_m[2] = z;
        s.orientation_wxyz[0] = 1.0;
        s.linear_velocity_m_s[0] = vx;
        s.radius_m = outer;
        s.width_m = spec.width_m;
        CHECK(vti_send_wheel_state(c, &s));
        CHECK(vti_wait_patch(c, (uint32_t)wheel, k, 10.0));
        VtiPatchHeader h;
        uint32_t n = 0;
        CHECK(vti_patch(c, (uint32_t)wheel, &h, NULL, 0, &n));
        EXPECT(n == h.nx * h.ny && n <= 65536, "patch size %u vs %u x %u", n, h.nx, h.ny);
        CHECK(vti_patch(c, (uint32_t)wheel, &h, nodes, 65536, &n));
        if (i == 0) {
            /* The traction model's closed form at node (1, 1): p = sigma_s + k * delta. */
            const VtiPatchNode *nd = &nodes[h.nx + 1];
            VtiContactSample smp = {{h.origin_m[0] + h.spacing_m, h.origin_m[1] + h.spacing_m, h.height_datum_m + nd->height_m - 0.01},
                                    {0.0, 0.0, 0.0}, 1e-3};
            double j = 0.0;
            VtiPointForce pf;
            CHECK(vti_point_forces(&params, &h, nodes, n, &smp, &j, 1, dt, &pf));
            double want = (double)nd->surface_stress_pa + (double)nd->stiffness_pa_m * 0.01;
            EXPECT(fabs(pf.pressure_pa - want) < 1e-6 * want && fabs(pf.force_on_soil_n[2] + want * 1e-3) < 1e-6 * want,
                   "point force %g Pa vs sigma_s + k delta = %g Pa", pf.pressure_pa, want);
            EXPECT(vti_point_forces(&params, &h, nodes, n + 1, &smp, &j, 1, dt, &pf) < 0 &&
                       strstr(vti_tire_last_error(), "nodes"), "a wrong node count is refused");
        }
        VtiPose pose = {{x, y, z}, omega * dt * (double)i, {vx, 0.0, 0.0}, omega, 0.0};
        VtiTireForces f;
        CHECK(vti_tire_contact(tire, &params, &h, nodes, n, &pose, dt, &f, points, VTI_MAX_CONTACTS));
        /* Action = reaction: the soil gets exactly minus the spindle's vertical force. */
        double soil = 0.0;
        for (uint32_t p = 0; p < f.n_contacts; p++) soil += (double)points[p].force_n[2];
        EXPECT(fabs(soil + f.spindle_force_n[2]) <= 1e-9 * fabs(f.spindle_force_n[2]) + 1e-9, "action %g vs reaction %g", soil,
               f.spindle_force_n[2]);
        CHECK(vti_send_contacts(c, (uint32_t)wheel, k, points, f.n_contacts));
        VtiSoilEnergy e;
        CHECK(vti_wait_energy(c, (uint32_t)wheel, k, 10.0, &e));
        EXPECT(isfinite(e.energy_total_j) && e.tick == k, "energy %g for tick %llu", e.energy_total_j, (unsigned long long)e.tick);
        total = e.energy_total_j;
        fz = f.spindle_force_n[2];
        if (i == ticks - 1) {
            EXPECT(f.spindle_force_n[0] > 0.0, "a driven wheel at 10 %% slip is pushed forward: Fx %g", f.spindle_force_n[0]);
        }
        VtiPose nan_pose = pose;
        nan_pose.centre_m[2] = NAN;
        EXPECT(vti_tire_contact(tire, &params, &h, nodes, n, &nan_pose, dt, &f, points, VTI_MAX_CONTACTS) < 0 &&
                   strstr(vti_tire_last_error(), "finite"), "a NaN pose is refused");
    }
    EXPECT(fz > 1000.0 && total > 0.0, "the pressed tire carries load (Fz %g N) and the soil absorbs energy (%g J)", fz, total);
    CHECK(vti_release_wheel(c, (uint32_t)wheel, 10.0));
    vti_disconnect(c);
    vti_tire_free(tire);
    printf("c_tire: %ld ticks, Fz %.1f N, soil energy %.3f J\n", ticks, fz, total);
    return 0;
}
