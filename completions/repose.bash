# bash completion for repose(1); `make install` puts it in
# share/bash-completion/completions/repose.
_repose()
{
    local cur prev verb
    cur=${COMP_WORDS[COMP_CWORD]}
    prev=${COMP_WORDS[COMP_CWORD-1]}
    verb=${COMP_WORDS[1]}
    if [ "$COMP_CWORD" -eq 1 ]; then
        COMPREPLY=($(compgen -W "run validate fill compare --help --version" -- "$cur"))
        return
    fi
    case $prev in
    --log) COMPREPLY=($(compgen -f -- "$cur")); return ;;
    --boundary) COMPREPLY=($(compgen -W "open closed" -- "$cur")); return ;;
    --nodata) COMPREPLY=($(compgen -W "outlet wall" -- "$cur")); return ;;
    --connectivity) COMPREPLY=($(compgen -W "4 8" -- "$cur")); return ;;
    --variant) COMPREPLY=($(compgen -W "original improved zhou" -- "$cur")); return ;;
    --format)
        if [ "$verb" = compare ]; then
            COMPREPLY=($(compgen -W "text json csv" -- "$cur"))
        else
            COMPREPLY=($(compgen -W "GTiff COG AAIGrid" -- "$cur"))
        fi
        return ;;
    --reference-kind|--candidate-kind)
        COMPREPLY=($(compgen -W "depth mask surface flood-status lake-id" -- "$cur")); return ;;
    --set)
        COMPREPLY=($(compgen -W "dem= band= material= repose_angle_deg= boundary= nodata= \
            time.start= time.end= time.step= time.output_every= solver.method= \
            solver.formulation= solver.tolerance= solver.max_iterations= \
            solver.on_no_convergence= output.dir= output.format= output.quicklooks= \
            output.overviews= output.lake_threshold_m= output.rasters= \
            sources[0].rate_mm_per_h= losses[0].rate_mm_per_h=" -- "$cur"))
        compopt -o nospace 2>/dev/null
        return ;;
    --max-cells|--jobs|--shard|--threshold-m|--band|--repose-angle-deg|--fail-below-iou|--list)
        return ;;
    esac
    if [[ $cur == -* ]]; then
        case $verb in
        run) COMPREPLY=($(compgen -W "--set --quiet --log --max-cells --resume --jobs --shard --help" -- "$cur")) ;;
        validate) COMPREPLY=($(compgen -W "--set --help" -- "$cur")) ;;
        fill) COMPREPLY=($(compgen -W "--repose-angle-deg --boundary --nodata --connectivity \
            --threshold-m --band --format --max-cells --variant --help" -- "$cur")) ;;
        compare) COMPREPLY=($(compgen -W "--threshold-m --dem --align --format --connectivity \
            --reference-kind --candidate-kind --fail-below-iou --list --max-cells --help" -- "$cur")) ;;
        esac
        return
    fi
    case $verb in
    run|validate) COMPREPLY=($(compgen -f -X '!*.y*ml' -- "$cur") $(compgen -d -- "$cur")) ;;
    *) COMPREPLY=($(compgen -f -- "$cur")) ;;
    esac
}
complete -F _repose repose
