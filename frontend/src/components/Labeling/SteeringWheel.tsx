import { useEffect, useRef } from "preact/hooks";
import { pointerEnd, pointerMove, pointerStart } from "../../lib/labeling/input";

export interface WheelHandle {
  /** θ and the correction in degrees; called every animation frame, so it writes the DOM directly. */
  update(thetaDeg: number, correctionDeg: number): void;
}

interface Props {
  handle: (h: WheelHandle | null) => void;
  rangeDeg: number;
}

/**
 * The steering wheel: rotated by the recorded θ, with the live correction as
 * an arc from θ toward where the car should steer. Drag it sideways with the
 * mouse or a finger to correct (input.ts gives the pointer priority).
 */
export function SteeringWheel({ handle, rangeDeg }: Props) {
  const wheel = useRef<SVGGElement>(null);
  const target = useRef<SVGLineElement>(null);
  const label = useRef<HTMLParagraphElement>(null);
  const root = useRef<SVGSVGElement>(null);

  useEffect(() => {
    let last = "";
    handle({
      update(thetaDeg, correctionDeg) {
        wheel.current?.setAttribute("transform", `rotate(${thetaDeg.toFixed(2)} 100 100)`);
        // The correction needle points at θ + c (scaled so the full device range is a quarter turn).
        const angle = ((thetaDeg + (correctionDeg / rangeDeg) * 90) * Math.PI) / 180;
        target.current?.setAttribute("x2", (100 + 88 * Math.sin(angle)).toFixed(1));
        target.current?.setAttribute("y2", (100 - 88 * Math.cos(angle)).toFixed(1));
        target.current?.setAttribute("opacity", Math.abs(correctionDeg) > 0.05 ? "1" : "0");
        const text = `θ ${thetaDeg.toFixed(1)}°, correction ${correctionDeg >= 0 ? "+" : ""}${correctionDeg.toFixed(1)}°`;
        if (text !== last && label.current) label.current.textContent = last = text;
      },
    });
    return () => handle(null);
  }, [handle, rangeDeg]);

  const onDown = (e: PointerEvent) => {
    const svg = root.current;
    if (!svg) return;
    svg.setPointerCapture(e.pointerId);
    pointerStart(e.clientX, svg.getBoundingClientRect().width / 2);
    e.preventDefault();
  };

  return (
    <figure class="wheel">
      <svg
        ref={root}
        viewBox="0 0 200 200"
        role="img"
        aria-label="Steering wheel: drag sideways to correct"
        onPointerDown={onDown}
        onPointerMove={(e) => pointerMove(e.clientX)}
        onPointerUp={() => pointerEnd()}
        onPointerCancel={() => pointerEnd()}
      >
        <g ref={wheel}>
          <circle cx="100" cy="100" r="80" fill="none" stroke="#334" stroke-width="14" />
          <circle cx="100" cy="100" r="16" fill="#334" />
          <path d="M20 100 H84 M116 100 H180 M100 116 V180" stroke="#334" stroke-width="10" />
          <rect x="94" y="13" width="12" height="16" rx="2" fill="#e5a100" />
        </g>
        <line
          ref={target}
          x1="100"
          y1="100"
          x2="100"
          y2="12"
          stroke="#d1461d"
          stroke-width="5"
          stroke-linecap="round"
          opacity="0"
        />
      </svg>
      <figcaption>
        <p ref={label} class="wheel__label" aria-live="off">
          θ 0.0°, correction +0.0°
        </p>
      </figcaption>
    </figure>
  );
}
