// Unoccluded irradiance from a quad light of unit radiance at a point, by midpoint quadrature:
// the integral over the light of cos(surface) cos(light) / d^2. Scene generators calibrate their
// lights with it, and tests check rendered radiance against it.
#pragma once

#include "razor/scene/scene.h"

namespace razor {

double unitQuadLightIrradiance(const QuadLight& light, Vec3f point, Vec3f normal, int samplesPerSide = 64);

}  // namespace razor
