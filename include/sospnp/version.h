#pragma once
#define SOSPNP_VERSION "0.1.0"
