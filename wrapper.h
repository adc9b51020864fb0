/* The one header bindgen reads: the system Embree's rtcore.h, 4 or 3 (build.rs decides). */
#if defined(RESTIR_EMBREE4)
#include <embree4/rtcore.h>
#else
#include <embree3/rtcore.h>
#endif
