/* A minimal C tire model: drives one wheel for N ticks through the VTI C API, pressing a
 * 4 x 4 footprint into the soil, and checks what comes back. Usage: c_wheel INSTANCE TICKS */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "vti.h"

#define CHECK(call)                                                              \
    do {                                                                         \
        if ((call) < 0) {                                                        \
            fprintf(stderr, "c_wheel: %s failed: %s\n", #call, vti_last_error()); \
            return 1;                                                            \
        }                                                                        \
    } while (0)

int main(int argc, char **argv) {
    if (argc != 3) {
        fprintf(stderr, "usage: c_wheel INSTANCE TICKS\n");
        return 2;
    }
    _Static_assert(sizeof(VtiWheelState) == 144, "wheel state layout");
    _Static_assert(sizeof(VtiContactPoint) == 48, "contact point layout");
    _Static_assert(sizeof(VtiSoilEnergy) == 56, "soil energy layout");
    const char *instance = argv[1];
    long ticks = strtol(argv[2], NULL, 10);
    VtiClient *c = vti_connect(instance, "c_wheel", 20.0);
    if (!c) {
        fprintf(stderr, "c_wheel: connect: %s\n", vti_last_error());
        return 1;
    }
    int32_t wheel = vti_register_wheel(c, -1, 10.0);
    CHECK(wheel);
    /* A daemon that has stepped before is not at tick 0: start where it says. */
    uint64_t start = vti_wheel_start_tick(c, (uint32_t)wheel);
    if (start == UINT64_MAX) {
        fprintf(stderr, "c_wheel: no start tick for wheel %d\n", wheel);
        return 1;
    }
    double last_total = 0.0, sinkage = 0.0;
    for (long k = (long)start; k < (long)start + ticks; k++) {
        double x = 0.3 + 0.004 * (double)(k - (long)start), y = 0.5;
        VtiWheelState s;
        memset(&s, 0, sizeof s);
        s.wheel_id = (uint32_t)wheel;
        s.tick = (uint64_t)k;
        s.position_m[0] = x;
        s.position_m[1] = y;
        s.position_m[2] = 0.3;
        s.orientation_wxyz[0] = 1.0;
        s.radius_m = 0.3;
        s.width_m = 0.2;
        CHECK(vti_send_wheel_state(c, &s));
        CHECK(vti_wait_patch(c, (uint32_t)wheel, (uint64_t)k, 10.0));
        VtiRoadSample r;
        CHECK(vti_road(c, (uint32_t)wheel, x, y, &r));
        if (!isfinite(r.height_m) || r.stiffness_pa_m <= 0.0 || r.uscs != 10u) {
            fprintf(stderr, "c_wheel: bad road sample at tick %ld: h %g k %g uscs %u\n", k, r.height_m, r.stiffness_pa_m, r.uscs);
            return 1;
        }
        if (k > 0 && r.height_m > -sinkage * 0.5) {
            fprintf(stderr, "c_wheel: the surface under the wheel did not sink (%g m after %g m)\n", r.height_m, sinkage);
            return 1;
        }
        VtiContactPoint p[16];
        for (int i = 0; i < 16; i++) {
            memset(&p[i], 0, sizeof p[i]);
            p[i].position_m[0] = x - 0.045 + 0.03 * (i % 4);
            p[i].position_m[1] = y - 0.045 + 0.03 * (i / 4);
            p[i].force_n[2] = -100.0f;
            p[i].area_m2 = 9e-4f;
        }
        CHECK(vti_send_contacts(c, (uint32_t)wheel, (uint64_t)k, p, 16));
        VtiSoilEnergy e;
        CHECK(vti_wait_energy(c, (uint32_t)wheel, (uint64_t)k, 10.0, &e));
        if (e.energy_total_j < last_total - 1e-6 || e.tick != (uint64_t)k) {
            fprintf(stderr, "c_wheel: energy went backwards or wrong tick (%g < %g, tick %llu)\n", e.energy_total_j, last_total, (unsigned long long)e.tick);
            return 1;
        }
        last_total = e.energy_total_j;
        sinkage = e.peak_sinkage_m;
    }
    if (vti_road(c, (uint32_t)wheel, 99.0, 99.0, &(VtiRoadSample){0}) == 0) {
        fprintf(stderr, "c_wheel: a road query far outside the patch must fail\n");
        return 1;
    }
    CHECK(vti_release_wheel(c, (uint32_t)wheel, 10.0));
    vti_disconnect(c);
    printf("c_wheel: %ld ticks, soil energy %.3f J, peak sinkage %.2f mm\n", ticks, last_total, sinkage * 1e3);
    return 0;
}
