// Umbrella header of the sospnp C++ API.
#pragma once

#include "sospnp/batch.h"
#include "sospnp/camera.h"
#include "sospnp/errors.h"
#include "sospnp/minimal_pnpl.h"
#include "sospnp/p3p.h"
#include "sospnp/pnpl.h"
#include "sospnp/ransac.h"
#include "sospnp/refine.h"
#include "sospnp/solve_pnp.h"
#include "sospnp/types.h"
#include "sospnp/version.h"
