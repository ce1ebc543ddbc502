// One filter pass per dispatch, 8x16 pixels per invocation (see
// include/buffer_io.glsl).
#include "../include/buffer_io.glsl"
#define SOURCE_ROW load_row
#include "../include/buffer_block.glsl"

void main() {
    filter_block();
}
