// One filter pass per dispatch, 8x16 pixels per invocation (see
// include/buffer_io.glsl).
#include "../include/buffer_io.glsl"
#define SOURCE_ROW load_row
// Image rows need no set-up and clamp at the top on their own.
#define SOURCE_BEGIN(x0, y)
#define SOURCE_TOP(y0, above, mid)
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
