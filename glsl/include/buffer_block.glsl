// The sliding-window main of both buffer paths: SOURCE_ROW(x0, y, row)
// yields the BW + 2 input pixels of row y around the block (image pixels
// for one pass, a recomputed intermediate row for the fused pair), called
// for consecutive rows after SOURCE_BEGIN(x0, first row); SOURCE_TOP fixes
// the row above the image where the source does not clamp it itself.
void filter_block() {
    ivec2 o = ivec2(gl_GlobalInvocationID.xy) * ivec2(BW, BH);
    // Loops are unrolled so that the rows live in registers: on lavapipe a
    // local array indexed at run time becomes per-lane memory traffic.
    vec4 above[BW + 2];
    vec4 mid[BW + 2];
    vec4 below[BW + 2];
    SOURCE_BEGIN(o.x, o.y - 1);
    SOURCE_ROW(o.x, o.y - 1, above);
    SOURCE_ROW(o.x, o.y, mid);
    SOURCE_TOP(o.y, above, mid);
    [[unroll]] for (int j = 0; j < BH; j++) {
        int y = o.y + j;
        SOURCE_ROW(o.x, y + 1, below);
        vec4 out_row[BW];
        [[unroll]] for (int i = 0; i < BW; i++) {
            out_row[i] = filter_pixel(ivec2(o.x + i, y),
                above[i], above[i + 1], above[i + 2],
                mid[i], mid[i + 1], mid[i + 2],
                below[i], below[i + 1], below[i + 2]);
        }
        // Padding pixels are written but never read (loads clamp to size).
        store_row(o.x, y, out_row);
        [[unroll]] for (int i = 0; i < BW + 2; i++) {
            above[i] = mid[i];
            mid[i] = below[i];
        }
    }
}
